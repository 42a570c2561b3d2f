# Live inference / closed-loop evaluation: segment every `period` control steps, hold the masks in between.
plugin: periodic
period: 3
inner:
  plugin: grounded_sam2
