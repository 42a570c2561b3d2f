# lerobot's SO-101 follower arm (lerobot.robots.so_follower), configured exactly as lerobot-record's
# --robot.* flags: every key besides `type` is a field of lerobot's SOFollowerRobotConfig.
type: so101_follower
port: /dev/ttyACM0     # `lerobot-find-port` tells which
id: my_follower        # the calibration file's name (lerobot-calibrate)
max_relative_target: null   # lerobot's own per-command cap (degrees); deploy clips as well
cameras:
  top:                 # observation.images.top: the camera the sensors are calibrated to
    type: opencv
    index_or_path: 0
    width: 640
    height: 480
    fps: 30
