"""The TI mmWave SDK ``.cfg`` chirp configuration -> the radar profile the ``mmwave`` sensor plugin and the
DCA1000 driver use, so one file configures the radar, the capture and the beamformer.

Commands read (mmWave SDK user guide, CLI commands): ``channelCfg <rxEn> <txEn> <cascading>``,
``adcCfg <numADCBits> <adcOutputFmt>``, ``profileCfg <id> <startFreq GHz> <idle us> <adcStart us> <rampEnd us>
<txPower> <txPhase> <slope MHz/us> <txStart us> <numAdcSamples> <sampleRate ksps> <hpf1> <hpf2> <rxGain>``,
``chirpCfg <start> <end> <profile> <freqVar> <slopeVar> <idleVar> <adcStartVar> <txMask>`` and ``frameCfg
<chirpStart> <chirpEnd> <loops> <frames> <period ms> <trigger> <delay>``. Other commands are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


class ChirpConfigError(ValueError):
    """A .cfg that is malformed or describes a capture the driver cannot read; the message names the field."""


@dataclass(frozen=True)
class RadarProfile:
    """One TDM-MIMO frame: ``n_loops`` repetitions of one chirp per transmitter in ``tx_order``."""

    n_rx: int
    tx_order: tuple[int, ...]  # the transmitter of each chirp of a loop (TDM)
    n_loops: int
    n_samples: int
    start_freq_ghz: float
    slope_mhz_per_us: float
    sample_rate_msps: float
    frame_period_ms: float
    complex_output: bool = True

    @property
    def n_tx(self) -> int:
        return len(self.tx_order)

    @property
    def frame_bytes(self) -> int:
        """Bytes of one frame in the DCA1000 stream: int16 I and Q per sample, per receiver, per chirp."""
        return self.n_loops * self.n_tx * self.n_rx * self.n_samples * 2 * 2

    def sensor_params(self) -> dict:
        """The ``mmwave`` plugin's chirp-profile arguments (its board gives the antenna geometry)."""
        return {
            "n_tx": self.n_tx,
            "n_rx": self.n_rx,
            "n_chirps": self.n_loops,
            "n_samples": self.n_samples,
            "start_freq_ghz": self.start_freq_ghz,
            "slope_mhz_per_us": self.slope_mhz_per_us,
            "sample_rate_msps": self.sample_rate_msps,
            "bandwidth_ghz": self.slope_mhz_per_us * self.n_samples / self.sample_rate_msps / 1000.0,
        }


def _numbers(line: str, command: str, count: int, where: str) -> list[float]:
    parts = line.split()[1:]
    if len(parts) < count:
        raise ChirpConfigError(f"{where}: {command} needs {count} values, got {len(parts)}: '{line.strip()}'")
    try:
        return [float(p) for p in parts]
    except ValueError as exc:
        raise ChirpConfigError(f"{where}: {command}: a value is not a number: '{line.strip()}'") from exc


def _bits(mask: int) -> list[int]:
    return [i for i in range(16) if mask >> i & 1]


def parse_cfg(text: str, where: str = "<cfg>") -> RadarProfile:
    """The profile of a .cfg's text (``where`` names it in errors)."""
    found: dict[str, list[float]] = {}
    chirps: list[list[float]] = []
    needs = {"channelCfg": 2, "adcCfg": 2, "profileCfg": 14, "chirpCfg": 8, "frameCfg": 5}
    for raw in text.splitlines():
        line = raw.split("%", 1)[0].strip()
        if not line:
            continue
        command = line.split()[0]
        if command not in needs:
            continue
        values = _numbers(line, command, needs[command], where)
        if command == "chirpCfg":
            chirps.append(values)
        else:
            found[command] = values
    for command in ("channelCfg", "profileCfg", "frameCfg"):
        if command not in found:
            raise ChirpConfigError(f"{where}: no {command} line")
    if not chirps:
        raise ChirpConfigError(f"{where}: no chirpCfg line")
    rx = _bits(int(found["channelCfg"][0]))
    tx_enabled = _bits(int(found["channelCfg"][1]))
    bits, fmt = (int(v) for v in found.get("adcCfg", [2, 1])[:2])
    if bits != 2:
        raise ChirpConfigError(f"{where}: adcCfg numADCBits={bits}: the reader takes 16-bit samples (2)")
    if fmt not in (1, 2):
        raise ChirpConfigError(f"{where}: adcCfg adcOutputFmt={fmt}: real ADC output (0) is not supported")
    profile = found["profileCfg"]
    start, end, loops = (int(v) for v in found["frameCfg"][:3])
    by_index = {}
    for c in chirps:
        for index in range(int(c[0]), int(c[1]) + 1):
            by_index[index] = c
    order = []
    for index in range(start, end + 1):
        if index not in by_index:
            raise ChirpConfigError(f"{where}: frameCfg uses chirp {index}, which no chirpCfg defines")
        chirp = by_index[index]
        if int(chirp[2]) != int(profile[0]):
            raise ChirpConfigError(
                f"{where}: chirpCfg {index}: profile {int(chirp[2])}, not {int(profile[0])}"
            )
        tx = _bits(int(chirp[7]))
        if len(tx) != 1 or tx[0] not in tx_enabled:
            raise ChirpConfigError(
                f"{where}: chirpCfg {index} txEnableMask={int(chirp[7])}: TDM needs one transmitter enabled "
                f"in channelCfg (txChannelEn={int(found['channelCfg'][1])})"
            )
        order.append(tx[0])
    if loops < 1 or not rx:
        raise ChirpConfigError(f"{where}: frameCfg numLoops={loops} and channelCfg rxChannelEn need >= 1")
    return RadarProfile(
        n_rx=len(rx),
        tx_order=tuple(order),
        n_loops=loops,
        n_samples=int(profile[9]),
        start_freq_ghz=float(profile[1]),
        slope_mhz_per_us=float(profile[7]),
        sample_rate_msps=float(profile[10]) / 1000.0,
        frame_period_ms=float(found["frameCfg"][4]),
    )


def load_cfg(path: str | Path) -> RadarProfile:
    path = Path(path).expanduser()
    if not path.is_file():
        raise ChirpConfigError(f"{path}: no such .cfg file")
    return parse_cfg(path.read_text(), str(path))
