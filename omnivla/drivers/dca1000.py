"""TI IWR6843ISK/AOP raw ADC frames through a DCA1000EVM: its UDP configuration protocol (port 4096), its
data stream (port 4098) reassembled into frames, and the xWR68xx 2-lane LVDS sample order decoded into the
``mmwave`` plugin's native (n_tx, n_rx, n_chirps, n_samples) complex64 frame.

Formats (TI DCA1000EVM user guide, SPRUIJ4, "Ethernet interface"; TI SWRA581, "mmWave Radar Device ADC Raw
Data Capture", readDCA1000 for xWR16xx/xWR68xx):
* a command is ``0xA55A``, the command code, the data size (uint16 each, little-endian), the data, ``0xEEAA``;
  the reply is ``0xA55A``, the command code, a status (0: success), ``0xEEAA``;
* a data packet is a uint32 sequence number, a uint48 count of the bytes sent before it, then the payload;
* in the byte stream a frame is its chirps in order (loop-major, one chirp per transmitter in the chirp
  configuration's order), each chirp every receiver's samples, as int16 groups ``I0 I1 Q0 Q1``.

A frame whose bytes did not all arrive (a lost packet) is returned flagged ``complete=False`` with its
missing byte count, never shifted into its neighbour; packets arriving out of order are placed by their
byte count.
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass, field

import numpy as np

from omnivla.sensors.ti_cfg import RadarProfile

CONFIG_PORT = 4096
DATA_PORT = 4098
HEADER, FOOTER = 0xA55A, 0xEEAA
COMMANDS = {
    "RESET_FPGA": 0x01,
    "CONFIG_FPGA_GEN": 0x03,
    "RECORD_START": 0x05,
    "RECORD_STOP": 0x06,
    "SYSTEM_CONNECT": 0x09,
    "CONFIG_PACKET_DATA": 0x0B,
    "READ_FPGA_VERSION": 0x0E,
}
PACKET_HEADER = struct.Struct("<I6s")  # sequence number, byte count (uint48)
MAX_PAYLOAD = 1456


class DCA1000Error(RuntimeError):
    """The DCA1000 refused a command, did not answer, or sent something that is not its protocol."""


# ---- configuration protocol ---------------------------------------------------------------------------
def command_packet(name: str, data: bytes = b"") -> bytes:
    return struct.pack("<HHH", HEADER, COMMANDS[name], len(data)) + data + struct.pack("<H", FOOTER)


def parse_reply(reply: bytes, name: str) -> int:
    """The status of the reply to ``name`` (0: success)."""
    if len(reply) < 8:
        raise DCA1000Error(f"{name}: a {len(reply)}-byte reply is not a DCA1000 reply (8 bytes)")
    header, code, status, footer = struct.unpack("<HHHH", reply[:8])
    if header != HEADER or footer != FOOTER or code != COMMANDS[name]:
        raise DCA1000Error(f"{name}: unexpected reply {reply[:8].hex()} (header, code {code:#x}, footer)")
    return status


# ---- data stream --------------------------------------------------------------------------------------
def data_packet(sequence: int, byte_count: int, payload: bytes) -> bytes:
    return PACKET_HEADER.pack(sequence, byte_count.to_bytes(6, "little")) + payload


def parse_data_packet(packet: bytes) -> tuple[int, int, bytes]:
    if len(packet) < PACKET_HEADER.size:
        raise DCA1000Error(f"a {len(packet)}-byte datagram is shorter than the DCA1000 packet header")
    sequence, count = PACKET_HEADER.unpack_from(packet)
    return sequence, int.from_bytes(count, "little"), packet[PACKET_HEADER.size :]


@dataclass
class RawFrame:
    """One frame of the stream: its index, bytes (zeros where lost) and how many bytes were lost."""

    index: int
    data: bytearray
    missing: int

    @property
    def complete(self) -> bool:
        return self.missing == 0


@dataclass
class FrameAssembler:
    """Places each packet's payload at its byte count and returns frames in order: a frame once all its bytes
    are in, or flagged incomplete once the next frame is complete or the stream is two frames past it. A late
    packet of a frame already returned is dropped (counted in ``late``), never shifted into the next frame."""

    frame_bytes: int
    _pending: dict[int, tuple[bytearray, np.ndarray]] = field(default_factory=dict)
    _next: int | None = None  # the next frame to return
    late: int = 0

    def add(self, byte_count: int, payload: bytes) -> list[RawFrame]:
        offset = byte_count
        if self._next is None:
            self._next = offset // self.frame_bytes
        while payload:
            index, start = divmod(offset, self.frame_bytes)
            take = min(len(payload), self.frame_bytes - start)
            if index < self._next:
                self.late += 1
            else:
                data, got = self._pending.setdefault(
                    index, (bytearray(self.frame_bytes), np.zeros(self.frame_bytes, dtype=bool))
                )
                data[start : start + take] = payload[:take]
                got[start : start + take] = True
            offset += take
            payload = payload[take:]
        return self._drain()

    def _drain(self) -> list[RawFrame]:
        out = []
        while self._pending:
            newest = max(self._pending)
            entry = self._pending.get(self._next)
            after = self._pending.get(self._next + 1)
            complete = entry is not None and entry[1].all()
            if not complete and newest < self._next + 2 and not (after is not None and after[1].all()):
                break
            data, got = entry or (bytearray(self.frame_bytes), np.zeros(self.frame_bytes, dtype=bool))
            out.append(RawFrame(self._next, data, int((~got).sum())))
            self._pending.pop(self._next, None)
            self._next += 1
        return out


# ---- sample order -------------------------------------------------------------------------------------
def decode_frame(data: bytes | bytearray, profile: RadarProfile) -> np.ndarray:
    """Frame bytes -> complex64 (n_tx, n_rx, n_chirps, n_samples), transmitters in index order (TX0 first,
    whatever order the chirp configuration fires them in), as the ``mmwave`` plugin's board lists them."""
    words = np.frombuffer(bytes(data), dtype="<i2").astype(np.float32)
    if words.size * 2 != profile.frame_bytes:
        raise DCA1000Error(f"a frame of {words.size * 2} bytes; the profile's is {profile.frame_bytes}")
    samples = np.empty(words.size // 2, dtype=np.complex64)
    samples[0::2] = words[0::4] + 1j * words[2::4]
    samples[1::2] = words[1::4] + 1j * words[3::4]
    cube = samples.reshape(profile.n_loops, profile.n_tx, profile.n_rx, profile.n_samples)
    by_index = np.argsort(profile.tx_order, kind="stable")
    return np.ascontiguousarray(cube.transpose(1, 2, 0, 3)[by_index])


def encode_frame(frame: np.ndarray, profile: RadarProfile) -> bytes:
    """Inverse of :func:`decode_frame` for int16-valued samples (what a replay device streams)."""
    slots = np.asarray(frame)[list(np.argsort(np.argsort(profile.tx_order, kind="stable")))]
    cube = slots.transpose(2, 0, 1, 3).reshape(-1)
    words = np.empty(cube.size * 2, dtype="<i2")
    real, imag = np.round(cube.real).astype("<i2"), np.round(cube.imag).astype("<i2")
    words[0::4], words[1::4], words[2::4], words[3::4] = real[0::2], real[1::2], imag[0::2], imag[1::2]
    return words.tobytes()


# ---- the driver ---------------------------------------------------------------------------------------
class DCA1000Radar:
    """Frames from a DCA1000EVM: ``start()`` connects and starts recording, ``read()`` returns the next
    frame (native complex64 and whether it is complete), ``stop()`` stops recording.

    The default addresses are the DCA1000's factory ones (the board at 192.168.33.180, the host at
    192.168.33.30); tests point them at a replay device on localhost.
    """

    def __init__(
        self,
        profile: RadarProfile,
        host: str = "192.168.33.30",
        board: tuple[str, int] = ("192.168.33.180", CONFIG_PORT),
        config_port: int = CONFIG_PORT,
        data_port: int = DATA_PORT,
        timeout_s: float = 2.0,
    ) -> None:
        self.profile = profile
        self.board = board
        self.timeout_s = timeout_s
        self.assembler = FrameAssembler(profile.frame_bytes)
        self.last_sequence = 0
        self._first_sequence: int | None = None
        self._received = 0
        self._config = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._config.bind((host, config_port))
            self._data.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
            self._data.bind((host, data_port))
        except OSError as exc:
            self.close()
            raise DCA1000Error(
                f"cannot listen on {host}:{config_port}/{data_port} ({exc}); is the host's Ethernet set to "
                f"{host} and no other capture (mmWave Studio, DCA1000EVM_CLI) running?"
            ) from exc
        self._config.settimeout(timeout_s)
        self._data.settimeout(timeout_s)
        self._ready: list[RawFrame] = []

    @property
    def lost_packets(self) -> int:
        """Packets not (yet) received among the sequence numbers seen so far (a late one still counts until
        it arrives)."""
        if self._first_sequence is None:
            return 0
        return self.last_sequence - self._first_sequence + 1 - self._received

    @property
    def config_address(self) -> tuple[str, int]:
        return self._config.getsockname()

    @property
    def data_address(self) -> tuple[str, int]:
        return self._data.getsockname()

    def command(self, name: str, data: bytes = b"") -> None:
        self._config.sendto(command_packet(name, data), self.board)
        try:
            reply, _ = self._config.recvfrom(64)
        except TimeoutError as exc:
            raise DCA1000Error(
                f"{name}: no reply from the DCA1000 at {self.board[0]}:{self.board[1]} in {self.timeout_s} s "
                "(powered, Ethernet cable in, SW2 set to the FPGA's 'software config'?)"
            ) from exc
        status = parse_reply(reply, name)
        if status != 0:
            raise DCA1000Error(f"{name}: the DCA1000 answered status {status} (failure)")

    def start(self) -> None:
        self.command("SYSTEM_CONNECT")
        self.command("RECORD_START")

    def stop(self) -> None:
        self.command("RECORD_STOP")

    def read(self) -> tuple[np.ndarray, RawFrame]:
        """The next frame: (native complex64 frame, the raw frame with ``complete`` and ``missing``)."""
        while not self._ready:
            try:
                packet, _ = self._data.recvfrom(MAX_PAYLOAD + 64)
            except TimeoutError as exc:
                raise DCA1000Error(f"no radar data for {self.timeout_s} s on {self.data_address}") from exc
            sequence, count, payload = parse_data_packet(packet)
            self._first_sequence = sequence if self._first_sequence is None else self._first_sequence
            self.last_sequence = max(self.last_sequence, sequence)
            self._received += 1
            self._ready.extend(self.assembler.add(count, payload))
        raw = self._ready.pop(0)
        return decode_frame(raw.data, self.profile), raw

    def close(self) -> None:
        self._config.close()
        self._data.close()
