"""TI .cfg profiles and the DCA1000EVM driver, against a replay device over real UDP sockets on localhost: a
radar frame from the forward model, streamed in DCA1000 packets with one lost and two swapped, comes back
bit for bit (the lost one flagged, never shifted) and gives the same sensor map as the frame itself."""

from __future__ import annotations

import socket
import struct
import threading

import numpy as np
import pytest

from omnivla.drivers.dca1000 import (
    MAX_PAYLOAD,
    DCA1000Error,
    DCA1000Radar,
    FrameAssembler,
    data_packet,
    decode_frame,
    encode_frame,
)
from omnivla.registry import SENSORS
from omnivla.sensors.rig import build_rig
from omnivla.sensors.ti_cfg import ChirpConfigError, RadarProfile, parse_cfg
from omnivla.sim.tabletop import TabletopSim

# an IWR6843ISK-style 3-TX TDM profile (TX0, TX2, TX1 per loop, as TI's 3D demo configurations fire them)
CFG = """
% IWR6843ISK, 3 TX x 4 RX
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 7 0
adcCfg 2 1
profileCfg 0 60 7 3 24 0 0 166 1 16 12500 0 0 158
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 4
chirpCfg 2 2 0 0 0 0 0 2
frameCfg 0 2 4 0 100 1 0
sensorStart
"""


def test_the_cfg_gives_the_profile_it_writes():
    profile = parse_cfg(CFG)
    assert (profile.n_rx, profile.tx_order, profile.n_loops, profile.n_samples) == (4, (0, 2, 1), 4, 16)
    assert (profile.start_freq_ghz, profile.slope_mhz_per_us, profile.sample_rate_msps) == (60.0, 166.0, 12.5)
    assert profile.frame_period_ms == 100.0
    assert profile.frame_bytes == 4 * 3 * 4 * 16 * 4  # loops x TX x RX x samples x (int16 I + Q)
    params = profile.sensor_params()
    assert params["bandwidth_ghz"] == pytest.approx(166 * 16 / 12.5 / 1000)  # the ADC-sampled sweep
    radar = SENSORS.build("mmwave", board="iwr6843isk", **params)
    assert radar.raw_spec().shape == (3, 4, 4, 16, 2)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda t: t.replace("profileCfg", "% profileCfg"), "no profileCfg"),
        (lambda t: t.replace("adcCfg 2 1", "adcCfg 2 0"), "adcOutputFmt=0"),
        (lambda t: t.replace("chirpCfg 1 1 0 0 0 0 0 4", "chirpCfg 1 1 0 0 0 0 0 5"), "txEnableMask=5"),
        (lambda t: t.replace("frameCfg 0 2 4", "frameCfg 0 3 4"), "chirp 3"),
        (
            lambda t: t.replace("channelCfg 15 7 0", "channelCfg 15 x 0"),
            "channelCfg: a value is not a number",
        ),
        (lambda t: t.replace("profileCfg 0 60 7 3 24", "profileCfg 0 60"), "profileCfg needs 14 values"),
    ],
)
def test_a_malformed_cfg_names_the_field(edit, field):
    with pytest.raises(ChirpConfigError, match=field):
        parse_cfg(edit(CFG), "isk.cfg")


def test_samples_decode_in_tis_documented_order():
    """SWRA581's readDCA1000 for xWR16xx/xWR68xx: int16 groups I0 I1 Q0 Q1, each chirp's receivers in turn."""
    profile = RadarProfile(4, (0, 2, 1), 2, 4, 60.0, 166.0, 12.5, 100.0)
    words, expected = [], np.zeros((3, 4, 2, 4), dtype=np.complex64)
    for loop in range(2):
        for slot, tx in enumerate(profile.tx_order):
            for rx in range(4):
                values = [1000 * loop + 100 * slot + 10 * rx + n for n in range(4)]
                for k in (0, 2):
                    words += [values[k], values[k + 1], -values[k], -values[k + 1]]
                expected[tx, rx, loop] = [v - 1j * v for v in values]
    decoded = decode_frame(struct.pack(f"<{len(words)}h", *words), profile)
    np.testing.assert_array_equal(decoded, expected)


def _forward_model_frame(profile: RadarProfile) -> tuple[object, np.ndarray]:
    """The radar plugin for ``profile`` and an int16-valued frame of a tabletop scene through its model."""
    radar = SENSORS.build("mmwave", board="iwr6843isk", **profile.sensor_params())
    sensors = {name: build_rig(name, {"plugin": name}) for name in ("thermal", "acoustic")} | {
        "mmwave": radar
    }
    live = TabletopSim(sensors).start("mmwave", seed=3)
    live.command(live.state)
    frame = radar.simulate(live.scene)
    scale = 8000.0 / np.abs(np.concatenate([frame.real.ravel(), frame.imag.ravel()])).max()
    return radar, (np.round(frame.real * scale) + 1j * np.round(frame.imag * scale)).astype(np.complex64)


class ReplayDCA1000(threading.Thread):
    """Answers the configuration commands and streams ``frames`` as DCA1000 packets to the host's data port,
    dropping the packets in ``drop`` and sending each pair in ``swap`` in reverse order."""

    def __init__(self, frames: list[bytes], host_data: tuple[str, int], drop=(), swap=()) -> None:
        super().__init__(daemon=True)
        self.config = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.config.bind(("127.0.0.1", 0))
        self.config.settimeout(5)
        self.stream, self.host_data, self.drop, self.swap = b"".join(frames), host_data, set(drop), dict(swap)
        self.commands: list[int] = []

    def run(self) -> None:
        for _ in range(2):  # SYSTEM_CONNECT, RECORD_START
            request, host = self.config.recvfrom(64)
            header, code, size = struct.unpack_from("<HHH", request)
            self.commands.append(code)
            self.config.sendto(struct.pack("<HHHH", 0xA55A, code, 0, 0xEEAA), host)
        packets = [
            data_packet(i + 1, offset, self.stream[offset : offset + MAX_PAYLOAD])
            for i, offset in enumerate(range(0, len(self.stream), MAX_PAYLOAD))
        ]
        order = list(range(len(packets)))
        for a, b in self.swap.items():
            order[a], order[b] = order[b], order[a]
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in order:
            if i not in self.drop:
                out.sendto(packets[i], self.host_data)


def test_a_replayed_frame_comes_back_bit_for_bit_and_a_lost_packet_is_flagged():
    profile = parse_cfg(CFG.replace("frameCfg 0 2 4", "frameCfg 0 2 16").replace(" 16 12500", " 64 12500"))
    radar, frame = _forward_model_frame(profile)
    frames = [frame, frame * 0 + 1, np.conj(frame)]
    per_frame = -(-profile.frame_bytes // MAX_PAYLOAD)
    assert profile.frame_bytes % MAX_PAYLOAD != 0  # packets straddle frames, as on the wire
    driver = DCA1000Radar(profile, host="127.0.0.1", board=("127.0.0.1", 0), config_port=0, data_port=0)
    replay = ReplayDCA1000(
        [encode_frame(f, profile) for f in frames], driver.data_address, drop={per_frame + 3}, swap={1: 2}
    )
    driver.board = replay.config.getsockname()
    replay.start()
    try:
        driver.start()
        got = [driver.read() for _ in range(3)]
    finally:
        driver.close()
        replay.join(timeout=5)
    assert replay.commands == [0x09, 0x05]  # SYSTEM_CONNECT, RECORD_START
    (first, raw0), (_, raw1), (third, raw2) = got
    assert [r.index for r in (raw0, raw1, raw2)] == [0, 1, 2]
    assert raw0.complete and raw2.complete  # the swapped packets placed by their byte count
    assert not raw1.complete and raw1.missing == MAX_PAYLOAD  # the lost packet: flagged, nothing shifted
    np.testing.assert_array_equal(first, frame)
    np.testing.assert_array_equal(third, np.conj(frame))
    assert driver.lost_packets == 1
    np.testing.assert_array_equal(radar.preprocess(first).values, radar.preprocess(frame).values)


def test_late_packets_of_a_returned_frame_are_dropped_not_shifted():
    assembler = FrameAssembler(frame_bytes=8)
    assert assembler.add(0, b"\x01" * 4) == []
    assert assembler.add(8, b"\x02" * 4) == []  # frame 0 waits for its second half
    flushed = assembler.add(12, b"\x02" * 4)  # frame 1 complete: frame 0 goes out incomplete, then frame 1
    assert [(f.index, f.missing) for f in flushed] == [(0, 4), (1, 0)]
    assert assembler.add(4, b"\x09" * 4) == [] and assembler.late == 1
    assert [(f.index, f.missing) for f in assembler.add(32, b"\x03" * 8)] == [(2, 8), (3, 8), (4, 0)]


def test_an_absent_board_is_a_clear_error():
    profile = parse_cfg(CFG)
    driver = DCA1000Radar(
        profile, host="127.0.0.1", board=("127.0.0.1", 9), config_port=0, data_port=0, timeout_s=0.2
    )
    try:
        with pytest.raises(
            DCA1000Error, match=r"SYSTEM_CONNECT: no reply from the DCA1000 at 127\.0\.0\.1:9"
        ):
            driver.start()
    finally:
        driver.close()


def test_the_radar_plugin_takes_its_chirp_profile_from_the_cfg_the_radar_runs(tmp_path):
    cfg = tmp_path / "isk.cfg"
    cfg.write_text(CFG)
    radar = SENSORS.build("mmwave", board="iwr6843isk", chirp_cfg=str(cfg))
    profile = parse_cfg(CFG)
    assert radar.raw_spec().shape == (3, 4, profile.n_loops, profile.n_samples, 2)
    assert radar.profile.slope_hz_per_s == pytest.approx(166e12) and radar.start_freq_hz == pytest.approx(
        60e9
    )
    explicit = SENSORS.build("mmwave", board="iwr6843isk", chirp_cfg=str(cfg), n_chirps=8)
    assert explicit.n_chirps == 8  # an explicit argument still wins
    with pytest.raises(ChirpConfigError, match="no such .cfg file"):
        SENSORS.build("mmwave", board="iwr6843isk", chirp_cfg=str(tmp_path / "missing.cfg"))
