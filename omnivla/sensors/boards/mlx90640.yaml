# Melexis MLX90640 (BAB, 55 deg variant), 32 x 24 px, degC from the vendor driver, NETD ~0.1 K.
kind: thermal
rows: 24
cols: 32
fov_deg: 55.0
netd_c: 0.1
blur_sigma_px: 0.6
input_format: mlx90640
