"""The radar heat map the mmWave SDK demo sends over UART, as a sensor of its own: a target at 20 degrees
peaks at 20 degrees, the map equals the ADC path's for a static scene, range bins follow the demo's FFT size,
and a heat map replayed through the UART driver gives the same map as the frame itself."""

from __future__ import annotations

import os
import threading
import tty

import numpy as np
import pytest

from omnivla.drivers.ti_uart import AZIMUTH_ELEVATION_HEATMAP, TLVReader, encode_frame
from omnivla.hardware.sources import TIUartSource
from omnivla.hardware.streams import FrameStream
from omnivla.registry import SENSORS
from tests.sensors.test_mmwave_sensor import _far_field_frame, _peak


@pytest.fixture(scope="module")
def radars():
    return SENSORS.build("mmwave"), SENSORS.build("mmwave_heatmap", dynamic_range_db=None, reference_db=0.0)


@pytest.mark.parametrize(("az", "el"), [(20.0, 0.0), (-10.0, 25.0)])
def test_a_target_peaks_at_its_direction(radars, az, el):
    adc, heat = radars
    m = heat.preprocess(heat.heatmap_from_adc(_far_field_frame(adc, az, el, 0.6)))
    got_az, got_el = _peak(m)
    assert abs(got_az - az) <= np.diff(m.azimuth_deg)[0] and abs(got_el - el) <= np.diff(m.elevation_deg)[0]
    assert heat.raw_shape == (64, 12)  # 64 samples: the demo's FFT has 64 bins; 3 TX x 4 RX


def test_a_static_scene_gives_the_adc_paths_map(radars):
    """Averaging over chirps before the cross-spectral matrix changes nothing for a static target."""
    adc, heat = radars
    frame = _far_field_frame(adc, 12.0, -8.0, 0.5) + 0.3 * _far_field_frame(adc, -25.0, 10.0, 0.8)
    np.testing.assert_allclose(
        heat.preprocess(heat.heatmap_from_adc(frame)).values, adc.preprocess(frame).values, atol=0.01
    )


def test_range_bins_follow_the_demos_fft_size():
    heat = SENSORS.build("mmwave_heatmap", n_samples=48)
    assert heat.n_range_bins == 64  # the next power of two
    adc = SENSORS.build("mmwave", n_samples=48)
    ranges, power = heat.range_profile(heat.heatmap_from_adc(_far_field_frame(adc, 0.0, 0.0, 0.6)))
    assert abs(ranges[np.argmax(power)] - 0.6) <= ranges[1]
    with pytest.raises(ValueError, match="n_range_bins: 32 is fewer than the chirp's 48 samples"):
        SENSORS.build("mmwave_heatmap", n_samples=48, n_range_bins=32)
    with pytest.raises(ValueError, match="clutter_removal"):
        SENSORS.build("mmwave_heatmap", clutter_removal=True)


def test_storage_round_trip_and_an_adc_frame_is_named(radars):
    adc, heat = radars
    frame = heat.heatmap_from_adc(_far_field_frame(adc, 5.0, 0.0, 0.6))
    np.testing.assert_array_equal(heat.from_storage(heat.to_storage(frame)), frame)
    assert heat.raw_spec().shape == (64, 12, 2)
    with pytest.raises(ValueError, match=r"heat map must be complex \(n_range_bins, virtual antennas\)"):
        heat.preprocess(_far_field_frame(adc, 5.0, 0.0, 0.6))


def test_a_heat_map_through_the_uart_driver_gives_the_frames_map():
    heat = SENSORS.build("mmwave_heatmap")
    adc = SENSORS.build("mmwave")
    frame = heat.heatmap_from_adc(_far_field_frame(adc, 20.0, 0.0, 0.6))
    scaled = np.round(frame * 2000.0)  # the demo's int16 fixed point
    pairs = np.stack([scaled.imag, scaled.real], axis=-1).astype("<i2").tobytes()  # (imag, real)
    stream = b"boot\r\n" + encode_frame(0, {AZIMUTH_ELEVATION_HEATMAP: pairs}) * 2
    master, slave = os.openpty()
    tty.setraw(slave)
    writer = threading.Thread(target=os.write, args=(master, stream))
    writer.start()
    try:
        source = TIUartSource(heat, reader=TLVReader(lambda n: os.read(slave, n)))
        radar = FrameStream("mmwave", source)
        radar.start()
        radar.wait_first(2.0)
        got = radar.latest().native
    finally:
        writer.join()
        os.close(master)
        os.close(slave)
    np.testing.assert_array_equal(got, scaled.astype(np.complex64))
    np.testing.assert_array_equal(
        heat.preprocess(got).values, heat.preprocess(scaled.astype(np.complex64)).values
    )
    assert abs(_peak(heat.preprocess(got))[0] - 20.0) <= np.diff(heat.azimuth_deg)[0]
    with pytest.raises(ValueError, match="set the sensor's plugin to mmwave_heatmap"):
        TIUartSource(adc)
