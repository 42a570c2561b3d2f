# lerobot's SO-101 leader arm (lerobot.teleoperators.so_leader), as lerobot-record's --teleop.* flags.
type: so101_leader
port: /dev/ttyACM1
id: my_leader
