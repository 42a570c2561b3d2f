# TI IWR6843ISK: 3 TX x 4 RX TDM-MIMO FMCW radar, 60-64 GHz. Antenna positions in wavelengths at the
# chirp's centre frequency, in the array's x-y plane (x right, y up, boresight +z; omnivla/sensors/scene.py), in raw-axis
# order (TX in TDM order). TX1 and TX3 (2 lambda apart) give 8 azimuth virtual elements at lambda/2; TX2
# sits lambda to the right and lambda/2 *higher* ("the ISK, in which the second antenna is elevated", TI E2E
# thread 913447; the lambda/2 elevation offset as in TI's IWR6843 EVM guides), giving a 4-element row
# lambda/2 above them.
kind: radar
start_freq_ghz: 60.0
slope_mhz_per_us: 60.012
sample_rate_msps: 4.4
n_samples: 256
n_chirps: 64            # chirps per TX in one frame
positions_unit: wavelength
tx_positions: [[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]]
rx_positions: [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.5, 0.0]]
az_min_deg: -60.0
az_max_deg: 60.0
n_az: 64
el_min_deg: -30.0
el_max_deg: 30.0
n_el: 32
