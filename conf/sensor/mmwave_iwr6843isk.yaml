# TI IWR6843ISK radar (omnivla/sensors/boards/iwr6843isk.yaml): 3 TX x 4 RX, 64 chirps/TX x 256 samples,
# 64 x 32 az/el grid over +-60 / +-30 deg. Same sensor name as sensor=mmwave (observation.sensors.mmwave).
mmwave:
  plugin: mmwave
  board: iwr6843isk
  min_range_m: 0.25
  max_range_m: 1.0
  vmin: -15.0
  vmax: 15.0
  colormap: jet
  calibration:        # rotate + crop of the synthetic rig for this grid; or a homography / projection
    rotation_deg: 0.0
    crop: [0.2899, 0.0007, 0.7724, 0.911]
