# FMCW mmWave radar (TDM-MIMO, 3 TX x 4 RX): range FFT, range gating, delay-and-sum beamforming (eq. 1).
# Every key besides `plugin` is an MmWaveRadar argument (plugins/sensors/mmwave.py). These are the synthetic
# rig's small defaults (they keep the training data small); sensor=mmwave_iwr6843isk selects a real board.
# A value set here wins over the board file's, which wins over the plugin's default; null: the board's, else
# the synthetic rig's (3 TX x 4 RX, 16 chirps of 64 samples sweeping 4 GHz from 60 GHz, 32 x 16 grid, +-40 deg).
mmwave:
  plugin: mmwave
  board: null         # iwr6843isk | iwr6843aop | /path/board.yaml (geometry + chirp profile)
  chirp_cfg: null     # /path/profile.cfg: the TI mmWave SDK .cfg the radar runs (its chirp profile wins over the board's)
  n_tx: null
  n_rx: null
  n_chirps: null
  n_samples: null
  start_freq_ghz: null
  bandwidth_ghz: null  # or slope_mhz_per_us + sample_rate_msps (a real chirp profile)
  min_range_m: 0.25   # range gate: image the tabletop, not the wall behind it
  max_range_m: 1.0
  clutter_removal: false  # mean over chirps; off for the static synthetic scenes
  combine: sum        # gated range bins: power sum | max
  n_az: null
  n_el: null
  snr_db: null        # forward model: per-ADC-sample SNR; null -> absolute noise_std
  vmin: -15.0         # colormap range in dB (or dynamic_range_db + reference_db: a number or "peak")
  vmax: 15.0
  colormap: jet       # inferno | turbo | jet | ironbow | ...
  calibration:
    rotation_deg: 0.0
    crop: [0.1899, 0.1376, 0.902, 0.7983]
