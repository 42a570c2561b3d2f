# Thermal camera: a radiometric °C raster (MLX90640-like 24x32), calibrated into the top RGB camera.
# Every key besides `plugin` is a ThermalCamera argument (plugins/sensors/thermal.py). A value set here wins
# over the camera file's, which wins over the plugin's default (null: the camera's, else the synthetic rig's).
thermal:
  plugin: thermal
  camera: null        # lepton35 | mlx90640 | /path/camera.yaml (resolution, FOV, NETD, native input format)
  rows: null          # synthetic rig: 24 x 32
  cols: null
  vmin: 15.0          # colormap range in °C: a colour means the same temperature in every frame
  vmax: 45.0
  colormap: inferno   # or ironbow
  # The paper's one-time calibration (rotate, crop in fractions of the rotated image, resize), inline or
  # as a path to a YAML file: calibration: /path/to/thermal_calibration.yaml (also: homography, projection)
  calibration:
    rotation_deg: 10.0
    crop: [0.0774, -0.0464, 0.8458, 0.9781]
