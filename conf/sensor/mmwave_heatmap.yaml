# mmWave radar without a DCA1000: the TI mmWave SDK demo's azimuth-elevation heat map over its UART
# (plugins/sensors/mmwave_heatmap.py; drivers.mmwave.type=ti_uart). Same sensor name as sensor=mmwave and
# every mmwave key works (board, chirp_cfg, range gate, grid, calibration); the colour range is relative to
# each frame's peak, since the demo's values are fixed-point FFT output.
mmwave:
  plugin: mmwave_heatmap
  board: null         # iwr6843isk | iwr6843aop | /path/board.yaml
  chirp_cfg: null     # the .cfg the demo runs (guiMonitor with the static azimuth heat map on)
  n_range_bins: null  # null: the demo's, the next power of two of the chirp's samples
  min_range_m: 0.25
  max_range_m: 1.0
  dynamic_range_db: 30.0
  reference_db: peak
  colormap: jet
  calibration:
    rotation_deg: 0.0
    crop: [0.1899, 0.1376, 0.902, 0.7983]
