# Model-free baseline: mask where the calibrated sensor value passes its threshold (°C or dB).
plugin: sensor
above: true
thresholds:
  thermal: 30.0
  mmwave: -10.0
  acoustic: -10.0
min_region_px: 4
dilate_px: 1
