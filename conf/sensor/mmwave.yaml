# FMCW mmWave radar: range FFT, range gating and delay-and-sum beamforming (paper eq. 1).
mmwave:
  plugin: mmwave
