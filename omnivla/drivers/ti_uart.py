"""The TI mmWave SDK out-of-box demo's UART output, for owners without a DCA1000: TLV frames found by their
magic word (bytes between frames are skipped, a frame cut short is dropped), the frame header read, and the
azimuth-elevation static heat map TLV decoded into complex (range bins, virtual antennas) snapshots.

Format (mmWave SDK 3.x user guide, "Output from the demo"): the magic word ``02 01 04 03 06 05 08 07``;
uint32 version, total packet length (header included), platform, frame number, CPU cycles, number of
detected objects, number of TLVs, subframe number; then per TLV a uint32 type, a uint32 payload length and
the payload. Type 8 (``MMWDEMO_OUTPUT_MSG_AZIMUT_ELEVATION_STATIC_HEAT_MAP``) holds int16 (imag, real) pairs,
range-bin major, one per virtual antenna. The ``mmwave`` plugin reads ADC frames (DCA1000); this input
gives the zero-Doppler snapshots per range bin for a beamformer that starts after the range FFT.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

MAGIC = bytes([2, 1, 4, 3, 6, 5, 8, 7])
HEADER = struct.Struct("<8s8I")  # magic, then the eight uint32 fields
TLV_HEADER = struct.Struct("<2I")
AZIMUTH_ELEVATION_HEATMAP = 8
MAX_PACKET = 1 << 20


class TLVError(RuntimeError):
    """The serial stream ended, or a heat map does not fit the profile; the message says which."""


@dataclass(frozen=True)
class TLVFrame:
    frame_number: int
    subframe: int
    tlvs: dict[int, bytes]

    def heatmap(self, n_range_bins: int, n_virtual: int) -> np.ndarray:
        """The azimuth-elevation heat map TLV as complex64 (n_range_bins, n_virtual)."""
        if AZIMUTH_ELEVATION_HEATMAP not in self.tlvs:
            raise TLVError(
                f"frame {self.frame_number} has no azimuth-elevation heat map TLV (type 8; enable it with "
                f"guiMonitor's staticAzimuthHeatMap in the .cfg); TLVs: {sorted(self.tlvs)}"
            )
        words = np.frombuffer(self.tlvs[AZIMUTH_ELEVATION_HEATMAP], dtype="<i2").astype(np.float32)
        if words.size != 2 * n_range_bins * n_virtual:
            raise TLVError(
                f"heat map of {words.size // 2} values; the profile gives {n_range_bins} range bins x "
                f"{n_virtual} virtual antennas = {n_range_bins * n_virtual}"
            )
        return (words[1::2] + 1j * words[0::2]).astype(np.complex64).reshape(n_range_bins, n_virtual)


def encode_frame(frame_number: int, tlvs: dict[int, bytes], subframe: int = 0) -> bytes:
    """A frame as the demo sends it (what a replay device writes)."""
    body = b"".join(TLV_HEADER.pack(kind, len(payload)) + payload for kind, payload in tlvs.items())
    total = HEADER.size + len(body)
    return HEADER.pack(MAGIC, 0x03050004, total, 0xA6843, frame_number, 0, 0, len(tlvs), subframe) + body


class TLVReader:
    """Frames from a byte source (``read(n) -> bytes``, e.g. ``serial.Serial.read``); ``skipped`` counts
    the bytes dropped while resynchronising on the magic word."""

    def __init__(self, read: Callable[[int], bytes]) -> None:
        self._read = read
        self._buffer = bytearray()
        self.skipped = 0

    def _fill(self, size: int) -> None:
        while len(self._buffer) < size:
            chunk = self._read(max(size - len(self._buffer), 64))
            if not chunk:
                raise TLVError("the radar's UART stream ended (unplugged, or the demo stopped?)")
            self._buffer += chunk

    def next_frame(self) -> TLVFrame:
        while True:
            self._fill(len(MAGIC))
            at = self._buffer.find(MAGIC)
            if at < 0:  # keep a possible magic prefix at the end
                self.skipped += len(self._buffer) - len(MAGIC) + 1
                del self._buffer[: len(self._buffer) - len(MAGIC) + 1]
                continue
            self.skipped += at
            del self._buffer[:at]
            self._fill(HEADER.size)
            _, _, total, _, frame_number, _, _, n_tlvs, subframe = HEADER.unpack_from(self._buffer)
            if not HEADER.size <= total <= MAX_PACKET:
                self.skipped += 1  # not a real header: look for the next magic word
                del self._buffer[:1]
                continue
            self._fill(total)
            packet = bytes(self._buffer[:total])
            cut = packet.find(MAGIC, len(MAGIC)) >= 0  # the next frame starts inside: this one was cut short
            tlvs = None if cut else self._tlvs(packet, n_tlvs)
            if tlvs is None:  # cut short by the next frame's magic word or garbage: resync after it
                self.skipped += 1
                del self._buffer[:1]
                continue
            del self._buffer[:total]
            return TLVFrame(frame_number, subframe, tlvs)

    @staticmethod
    def _tlvs(packet: bytes, count: int) -> dict[int, bytes] | None:
        out, offset = {}, HEADER.size
        for _ in range(count):
            if offset + TLV_HEADER.size > len(packet):
                return None
            kind, length = TLV_HEADER.unpack_from(packet, offset)
            offset += TLV_HEADER.size
            if offset + length > len(packet):
                return None
            out[kind] = packet[offset : offset + length]
            offset += length
        return out if offset == len(packet) else None


def open_serial(port: str, baudrate: int = 921600, timeout_s: float = 1.0) -> TLVReader:
    """The demo's data port (the second of the board's two USB serial ports) through pyserial."""
    try:
        import serial
    except ImportError as exc:
        raise TLVError('the radar UART needs pyserial: pip install -e ".[hardware]"') from exc
    try:
        port_ = serial.Serial(port, baudrate=baudrate, timeout=timeout_s)
    except serial.SerialException as exc:
        raise TLVError(f"cannot open the radar's data port {port} ({exc})") from exc
    return TLVReader(port_.read)
