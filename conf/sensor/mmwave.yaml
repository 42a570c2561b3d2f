# FMCW mmWave radar (TDM-MIMO, 3 TX x 4 RX): range FFT, range gating, delay-and-sum beamforming (eq. 1).
# Every key besides `plugin` is an MmWaveRadar argument (plugins/sensors/mmwave.py).
mmwave:
  plugin: mmwave
  n_tx: 3
  n_rx: 4
  n_chirps: 16
  n_samples: 64
  min_range_m: 0.25   # range gate: image the tabletop, not the wall behind it
  max_range_m: 1.0
  clutter_removal: false
  n_az: 32
  n_el: 16
  vmin: -15.0         # colormap range in dB
  vmax: 15.0
  colormap: jet
  calibration:
    rotation_deg: 0.0
    crop: [0.1899, 0.1376, 0.902, 0.7983]
