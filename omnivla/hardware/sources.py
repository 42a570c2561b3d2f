"""Each sensor's driver, chosen and configured by name (``drivers.<sensor>.type``), as a stream the record and
deploy commands align to the control tick.

Types: ``lepton`` (FLIR Lepton 3.5 on PureThermal, UVC Y16), ``mlx90640`` (I2C), ``dca1000`` (TI radar raw
ADC through a DCA1000EVM, profile from the radar's ``.cfg``), ``ti_uart`` (the SDK demo's heat map over its
UART, for the ``mmwave_heatmap`` plugin), ``mic_array`` (ReSpeaker arrays through
sounddevice), ``sim`` (the simulated robot's own sensors, behind the same interface). A driver's first frame
is checked against the sensor plugin that will read it; a mismatch names both.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from omnivla.hardware.streams import FrameStream, Sample, SensorStreamError, Stream, WindowStream


class LeptonSource:
    def __init__(self, device: int | str = 0, telemetry_rows: int = 0, capture=None) -> None:
        self.device, self.telemetry_rows, self.capture = device, telemetry_rows, capture
        self.description = f"lepton {device}"
        self._camera = None

    def start(self) -> None:
        from omnivla.drivers.lepton import LeptonCamera

        extra = {} if self.capture is None else {"capture": self.capture}  # tests: a replay capture
        self._camera = LeptonCamera(self.device, self.telemetry_rows, **extra)

    def read(self) -> Sample:
        frame = self._camera.read()
        return Sample(frame.centikelvin, frame.timestamp)

    def stop(self) -> None:
        if self._camera is not None:
            self._camera.close()


class MLX90640Source:
    def __init__(self, refresh_hz: float = 8) -> None:
        self.refresh_hz = refresh_hz
        self.description = f"mlx90640 at {refresh_hz} Hz"
        self._camera = None

    def start(self) -> None:
        from omnivla.drivers.mlx90640 import MLX90640Camera

        self._camera = MLX90640Camera(self.refresh_hz)

    def read(self) -> Sample:
        frame = self._camera.read()
        return Sample(frame.celsius, frame.timestamp)

    def stop(self) -> None:
        pass


class DCA1000Source:
    """Frames of the radar started with ``cfg`` (the TI mmWave SDK ``.cfg``); a frame with a lost packet is
    flagged incomplete, never used."""

    def __init__(self, cfg: str, host: str = "192.168.33.30", board_ip: str = "192.168.33.180") -> None:
        from omnivla.sensors.ti_cfg import load_cfg

        self.profile = load_cfg(cfg)
        self.host, self.board_ip = host, board_ip
        self.description = f"dca1000 at {board_ip}"
        self._radar = None

    def start(self) -> None:
        from omnivla.drivers.dca1000 import CONFIG_PORT, DCA1000Radar

        self._radar = DCA1000Radar(self.profile, host=self.host, board=(self.board_ip, CONFIG_PORT))
        self._radar.start()

    def read(self) -> Sample:
        frame, raw = self._radar.read()
        return Sample(frame, time.monotonic(), complete=raw.complete)

    def stop(self) -> None:
        if self._radar is not None:
            try:
                self._radar.stop()
            finally:
                self._radar.close()


class TIUartSource:
    """The mmWave SDK demo's heat map over the UART data port, for the ``mmwave_heatmap`` plugin (no
    DCA1000). ``reader`` (tests) replaces the serial port with any byte source's TLV reader."""

    def __init__(self, plugin, port: str = "/dev/ttyUSB1", baudrate: int = 921600, reader=None) -> None:
        if not hasattr(plugin, "n_range_bins"):
            raise ValueError(
                f"drivers.<radar>.type=ti_uart gives heat maps: set the sensor's plugin to mmwave_heatmap "
                f"(sensor=mmwave_heatmap), not '{plugin.registry_name}'"
            )
        self.plugin, self.port, self.baudrate, self._reader = plugin, port, baudrate, reader
        self.description = f"ti_uart {port}"

    def start(self) -> None:
        if self._reader is None:
            from omnivla.drivers.ti_uart import open_serial

            self._reader = open_serial(self.port, self.baudrate)

    def read(self) -> Sample:
        frame = self._reader.next_frame()
        return Sample(frame.heatmap(*self.plugin.raw_shape), time.monotonic())

    def stop(self) -> None:
        pass


class MicArraySource:
    """A ReSpeaker array (``layout``) streaming at the acoustic plugin's rate and window."""

    def __init__(self, plugin, layout: str = "respeaker_6mic", device: int | str | None = None) -> None:
        from omnivla.drivers.mic_array import MicArray, check_against

        self.array = MicArray(layout, plugin.sample_rate, plugin.n_samples, device)
        check_against(self.array, plugin.n_mics, plugin.sample_rate, plugin.n_samples)
        self.description = f"mic_array {layout} {device if device is not None else '(default device)'}"

    @property
    def last_block_at(self) -> float | None:
        return self.array.last_block_at

    def start(self) -> None:
        self.array.start()

    def window(self):
        return self.array.window()

    def stop(self) -> None:
        self.array.stop()


def _frames(make: Callable[..., Any]) -> Callable[..., Stream]:
    return lambda name, plugin, robot, **kw: FrameStream(name, make(**kw))


def _dca1000(name: str, plugin, robot, **kwargs) -> Stream:
    source = DCA1000Source(**kwargs)
    check_profile(name, source.profile, plugin)
    return FrameStream(name, source)


def check_profile(name: str, profile, plugin) -> None:
    """The radar's ``.cfg`` streams the frames the plugin reads (TX, RX, chirps, samples), else an error
    naming the field and the key that sets it."""
    want = {
        "n_tx": plugin.n_tx,
        "n_rx": plugin.n_rx,
        "n_chirps": plugin.n_chirps,
        "n_samples": plugin.n_samples,
    }
    have = {k: v for k, v in profile.sensor_params().items() if k in want}
    differ = {k: (have[k], want[k]) for k in want if int(have[k]) != int(want[k])}
    if differ:
        fields = ", ".join(f"{k} {a} in the .cfg vs {b} in the plugin" for k, (a, b) in differ.items())
        raise ValueError(
            f"drivers.{name}.cfg: the radar streams other frames than sensor '{name}' reads ({fields}); "
            f"give the plugin the same file: sensor.{name}.chirp_cfg=<the .cfg>"
        )


DRIVERS: dict[str, Callable[..., Stream]] = {
    "lepton": _frames(LeptonSource),
    "mlx90640": _frames(MLX90640Source),
    "dca1000": _dca1000,
    "ti_uart": lambda name, plugin, robot, **kw: FrameStream(name, TIUartSource(plugin, **kw)),
    "mic_array": lambda name, plugin, robot, **kw: WindowStream(name, MicArraySource(plugin, **kw)),
}


def build_streams(drivers: Mapping[str, Mapping[str, Any]], plugins: Mapping[str, Any], robot) -> dict:
    """A stream per sensor of ``plugins`` from its ``drivers`` entry (``type`` plus the driver's arguments).
    ``type: sim`` asks the robot for its simulated sensor (``robot.sensor_source(name)``)."""
    streams: dict[str, Stream] = {}
    for name, plugin in plugins.items():
        if name not in drivers:
            raise ValueError(
                f"drivers.{name}: no driver configured for sensor '{name}' (set drivers.{name}.type to one "
                f"of {', '.join([*DRIVERS, 'sim'])})"
            )
        spec = dict(drivers[name])
        kind = str(spec.pop("type", ""))
        unset = [key for key, value in spec.items() if value == "???"]
        if unset:
            raise ValueError(f"drivers.{name}.{unset[0]}: not set (e.g. drivers.{name}.{unset[0]}=<value>)")
        if kind == "sim":
            if not hasattr(robot, "sensor_source"):
                raise ValueError(
                    f"drivers.{name}.type=sim: robot '{getattr(robot, 'name', robot)}' has no simulated "
                    "sensors (use a hardware driver, or robot=mujoco)"
                )
            streams[name] = FrameStream(name, robot.sensor_source(name, **spec))
        elif kind in DRIVERS:
            try:
                streams[name] = DRIVERS[kind](name, plugin, robot, **spec)
            except TypeError as exc:  # an argument the driver does not take
                raise ValueError(f"drivers.{name} ({kind}): {exc}") from exc
        else:
            raise ValueError(
                f"drivers.{name}.type: unknown '{kind}'; choose from {', '.join([*DRIVERS, 'sim'])}"
            )
    return streams


def check_fits(name: str, stream: Stream, plugin) -> None:
    """The stream's frame is what the plugin reads (its storage conversion accepts it), else an error naming
    the sensor, the driver and both formats."""
    sample = stream.latest()
    want = tuple(plugin.raw_spec().shape)
    try:
        stored = np.asarray(plugin.to_storage(sample.native))
        if stored.shape != want:
            raise ValueError(f"stored as {stored.shape}, the plugin stores {want}")
    except Exception as exc:
        native = getattr(sample.native, "shape", None), getattr(sample.native, "dtype", None)
        raise SensorStreamError(
            f"sensor '{name}': the frames of {stream.source.description} ({native[1]} {native[0]}) do not "
            f"fit the '{plugin.registry_name}' plugin (stored as {want}): {exc}. Configure the "
            f"plugin for this device (e.g. sensor.{name}.camera / board / chirp_cfg)"
        ) from exc
