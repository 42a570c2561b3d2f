# Fixed boxes [x0, y0, x1, y1] in fractions of the frame (fractions: false for pixels); a list for every
# sensor, or {sensor: list}.
plugin: boxes
fractions: true
boxes:
  - [0.25, 0.25, 0.75, 0.75]
