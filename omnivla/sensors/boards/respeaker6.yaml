# Seeed ReSpeaker 6-mic circular array: radius 46.3 mm, 16 kHz. Mic k (raw column k) at angle 60 k degrees
# from +x, metres in the array's x-y plane (x right, y up, boresight +z; omnivla/sensors/scene.py).
kind: microphones
sample_rate: 16000
positions_unit: m
mic_positions:
  - [0.0463, 0.0]
  - [0.02315, 0.040097]
  - [-0.02315, 0.040097]
  - [-0.0463, 0.0]
  - [-0.02315, -0.040097]
  - [0.02315, -0.040097]
az_min_deg: -60.0
az_max_deg: 60.0
n_az: 64
el_min_deg: -60.0
el_max_deg: 60.0
n_el: 32
