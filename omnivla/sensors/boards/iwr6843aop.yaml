# TI IWR6843AOP (antenna on package), idealised as its 4 x 3 planar virtual array: 4 RX along x and
# 3 TX along y, all lambda/2 apart, so azimuth and elevation resolve alike. Positions in wavelengths at the
# centre frequency, raw-axis order (TX in TDM order).
kind: radar
start_freq_ghz: 60.0
slope_mhz_per_us: 60.012
sample_rate_msps: 4.4
n_samples: 256
n_chirps: 64
positions_unit: wavelength
tx_positions: [[0.0, 0.0], [0.0, 0.5], [0.0, 1.0]]
rx_positions: [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.5, 0.0]]
az_min_deg: -60.0
az_max_deg: 60.0
n_az: 64
el_min_deg: -60.0
el_max_deg: 60.0
n_el: 32
