# FLIR Lepton 3.5 radiometric, 160 x 120 px, 57 deg horizontal FOV, NETD ~50 mK. Over PureThermal (UVC Y16)
# a pixel is centikelvin (degC = v / 100 - 273.15); with telemetry on, rows are added and stripped here.
kind: thermal
rows: 120
cols: 160
fov_deg: 57.0
netd_c: 0.05
blur_sigma_px: 0.7
input_format: lepton35_centikelvin
telemetry_rows: 0
