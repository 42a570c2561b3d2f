# Thermal camera (MLX90640-like 24x32 °C raster), calibrated into the top RGB camera.
thermal:
  plugin: thermal
