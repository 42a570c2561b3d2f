# 6-microphone circular array (ReSpeaker-like): broadband delay-and-sum steered response power.
# Every key besides `plugin` is a MicArray argument (plugins/sensors/acoustic.py). These are the synthetic
# rig's defaults; `geometry: respeaker6` (or a YAML path) loads a real array and its 64 x 32 grid.
acoustic:
  plugin: acoustic
  geometry: null      # respeaker6 | /path/array.yaml; or mic_positions: [[x, y], ...] in metres
  # a value set here wins over the array file's, which wins over the plugin's default; null: the array's,
  # else the synthetic rig's (6 mics on a 46.3 mm circle, 16 kHz, 32 x 16 grid over +-40 deg)
  n_mics: null
  radius_m: null
  sample_rate: null
  n_fft: 512
  f_min_hz: 500.0     # band of interest (a ringtone's band)
  f_max_hz: 4000.0
  phat: false         # SRP-PHAT whitening
  n_az: null
  n_el: null
  vmin: -4.0          # colormap range in dB (or dynamic_range_db + reference_db: a number or "peak")
  vmax: 6.0
  colormap: turbo
  calibration:
    rotation_deg: 0.0
    crop: [0.063, 0.1776, 0.8376, 0.8912]
