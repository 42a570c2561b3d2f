"""The mmWave SDK UART reader on a pseudo-terminal: frames with garbage between them and one cut short come
back whole and in order (the cut one dropped), and the heat map TLV decodes to its complex values."""

from __future__ import annotations

import os
import threading
import tty

import numpy as np
import pytest

from omnivla.drivers.ti_uart import AZIMUTH_ELEVATION_HEATMAP, TLVError, TLVReader, encode_frame


def _heatmap(seed: int, bins: int = 16, virtual: int = 12) -> tuple[np.ndarray, bytes]:
    rng = np.random.default_rng(seed)
    imag, real = rng.integers(-3000, 3000, (2, bins, virtual)).astype("<i2")
    pairs = np.stack([imag, real], axis=-1)  # the demo's (imag, real) order
    return (real + 1j * imag).astype(np.complex64), pairs.tobytes()


def test_frames_come_back_across_garbage_and_a_cut_frame_is_dropped():
    maps = [_heatmap(s) for s in range(3)]
    frames = [
        encode_frame(n, {AZIMUTH_ELEVATION_HEATMAP: raw, 6: b"\x00" * 24}) for n, (_, raw) in enumerate(maps)
    ]
    stream = b"\x07\x08\xff boot log\r\n" + frames[0] + b"\x02\x01\x04" + frames[1][:50] + b"junk" + frames[2]
    master, slave = os.openpty()
    tty.setraw(slave)
    writer = threading.Thread(target=os.write, args=(master, stream))
    writer.start()
    try:
        reader = TLVReader(lambda n: os.read(slave, n))
        first, second = reader.next_frame(), reader.next_frame()
    finally:
        writer.join()
        os.close(master)
        os.close(slave)
    assert [first.frame_number, second.frame_number] == [0, 2]  # frame 1 was cut short: dropped
    np.testing.assert_array_equal(first.heatmap(16, 12), maps[0][0])
    np.testing.assert_array_equal(second.heatmap(16, 12), maps[2][0])
    assert reader.skipped > 0


def test_a_heat_map_that_does_not_fit_the_profile_or_a_missing_one_is_named():
    _, raw = _heatmap(0)
    chunks = iter([encode_frame(5, {AZIMUTH_ELEVATION_HEATMAP: raw}), encode_frame(6, {2: b"x"})])
    reader = TLVReader(lambda n: next(chunks, b""))
    with pytest.raises(TLVError, match="16 range bins x 8 virtual antennas"):
        reader.next_frame().heatmap(16, 8)
    with pytest.raises(TLVError, match="no azimuth-elevation heat map TLV"):
        reader.next_frame().heatmap(16, 12)
    ended = TLVReader(lambda n: b"")
    with pytest.raises(TLVError, match="stream ended"):
        ended.next_frame()
