# The paper's hardware (omnivla.hardware.sources). Configure the plugins to match: sensor.thermal.camera=lepton35,
# sensor.mmwave.board=iwr6843isk with sensor.mmwave.chirp_cfg=<the same .cfg>, and the acoustic array's geometry.
thermal:
  type: lepton         # FLIR Lepton 3.5 on PureThermal (UVC Y16, TLinear on); or mlx90640 (refresh_hz)
  device: 0            # /dev/videoN or its index
  telemetry_rows: 0    # 2 with telemetry enabled
mmwave:
  type: dca1000        # raw ADC through a DCA1000EVM; start the radar with this .cfg first
  cfg: ???             # the TI mmWave SDK profile .cfg
  host: 192.168.33.30
  board_ip: 192.168.33.180
  # without a DCA1000 (with sensor=mmwave_heatmap): {type: ti_uart, port: /dev/ttyUSB1, baudrate: 921600}
acoustic:
  type: mic_array
  layout: respeaker_6mic   # or respeaker_usb_4mic
  device: null             # sounddevice's device name or index (python -m sounddevice lists them)
