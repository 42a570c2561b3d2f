# VLA-RAW: RGB camera(s) + the calibrated, colormapped sensor image (no mask, no overlay).
mode: raw
