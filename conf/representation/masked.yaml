# OmniVLA: RGB camera(s) + the sensor-masked image (paper eq. 3). alpha: a float or {sensor: float}.
mode: masked
alpha: 1.0
empty_mask: rgb     # when the segmenter finds nothing: rgb (plain RGB), raw (the sensor image) or raise
