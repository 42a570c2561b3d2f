"""FMCW radar on the IWR6843 boards: localisation, range, resolution, occluders, clutter, batching."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.registry import SENSORS
from omnivla.sensors.fmcw import Occluder, fmcw_frame
from omnivla.sensors.scene import Gripper, Scene, SceneObject, world_to_angles


@pytest.fixture(scope="module")
def isk():
    return SENSORS.build("mmwave", board="iwr6843isk", n_chirps=2, max_range_m=1.5)


@pytest.fixture(scope="module")
def aop():
    return SENSORS.build("mmwave", board="iwr6843aop", n_chirps=2, max_range_m=1.5)


def _point(r: float, az: float, el: float) -> np.ndarray:
    th, ph = np.deg2rad(az), np.deg2rad(el)
    return r * np.array([np.cos(ph) * np.sin(th), np.sin(ph), np.cos(ph) * np.cos(th)])


def _frame(radar, targets, snr_db=None, seed=0, equal_power=False):
    pts = np.array([_point(*t) for t in targets])
    rcs = np.array([t[0] ** 4 for t in targets]) if equal_power else np.ones(len(pts))  # cancels 1/R⁴
    return fmcw_frame(
        radar.profile,
        radar.tx_positions,
        radar.rx_positions,
        pts,
        rcs,
        snr_db=snr_db,
        rng=np.random.default_rng(seed),
    )


def _peak(m):
    i, j = np.unravel_index(np.argmax(m.values), m.values.shape)
    return m.azimuth_deg[j], m.elevation_deg[i], i, j


def test_board_geometry_and_profile(isk) -> None:
    lam = isk.wavelength
    assert isk.raw_shape == (3, 4, 2, 256)
    xs = np.sort(isk.element_positions[np.isclose(isk.element_positions[:, 1], 0), 0]) / lam
    assert np.allclose(np.diff(xs), 0.5) and len(xs) == 8  # 8 azimuth elements at λ/2
    high = isk.element_positions[np.isclose(isk.element_positions[:, 1], lam / 2)]
    assert len(high) == 4
    assert isk.start_freq_hz >= 60e9 and isk.start_freq_hz + isk.bandwidth_hz <= 64e9
    assert np.isclose(isk.range_resolution, 299_792_458.0 * 4.4e6 / (2 * 60.012e12 * 256))
    assert len(isk.azimuth_deg) == 64 and len(isk.elevation_deg) == 32


# TI's IWR6843ISK antennas, in wavelengths relative to TX1/RX1 (x right, y up, seen from the front):
# RX1-RX4 at lambda/2 pitch; TX3 2 lambda right of TX1; TX2 lambda right of TX1 and lambda/2 up ("the ISK,
# in which the second antenna is elevated": TI E2E thread 913447; the lambda/2 elevation offset of TX2:
# TI SWRU585, IWR6843L EVM user's guide, sec. 4.1, the same antenna pattern).
TI_ISK_TX = [[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]]
TI_ISK_RX = [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.5, 0.0]]


def test_isk_board_matches_ti_antenna_geometry(isk) -> None:
    lam = isk.wavelength
    tx, rx = isk.tx_positions / lam, isk.rx_positions / lam
    np.testing.assert_allclose(tx - tx[0], TI_ISK_TX, atol=1e-9)
    np.testing.assert_allclose(rx - rx[0], TI_ISK_RX, atol=1e-9)


@pytest.mark.parametrize("el", [15.0, -15.0])
def test_isk_images_a_target_above_boresight_above_it(isk, el) -> None:
    """Echoes made with TI's geometry, not the board file's: the board's beamformer images them there."""
    lam = isk.wavelength
    raw = fmcw_frame(
        isk.profile,
        np.asarray(TI_ISK_TX) * lam,
        np.asarray(TI_ISK_RX) * lam,
        _point(0.8, 10.0, el)[None],
        np.ones(1),
        rng=np.random.default_rng(0),
    )
    az, got_el, _, _ = _peak(isk.preprocess(raw))
    assert abs(got_el - el) < 6.0 and abs(az - 10.0) < 4.0


@pytest.mark.parametrize("board", ["isk", "aop"])
def test_localisation_over_the_fov(board, request) -> None:
    radar = request.getfixturevalue(board)
    step_az, step_el = np.diff(radar.azimuth_deg)[0], np.diff(radar.elevation_deg)[0]
    az_grid = np.linspace(0.8 * radar.azimuth_deg[0], 0.8 * radar.azimuth_deg[-1], 5)
    el_grid = np.linspace(0.6 * radar.elevation_deg[0], 0.6 * radar.elevation_deg[-1], 3)
    errors = []
    for n, (az, el) in enumerate((a, e) for a in az_grid for e in el_grid):
        r = 0.5 + 0.05 * n
        paz, pel, _, _ = _peak(radar.preprocess(_frame(radar, [(r, az, el)])))
        assert abs(paz - az) <= step_az + 1e-9 and abs(pel - el) <= step_el + 1e-9
        raw = _frame(radar, [(r, az, el)], snr_db=10.0, seed=n)
        m = radar.preprocess(raw)
        paz, pel, i, j = _peak(m)
        errors.append(abs(paz - az))
        assert abs(radar.range_of_peak(raw)[i, j] - r) <= radar.range_resolution
    assert np.median(errors) <= 0.1 * radar.beamwidth_deg


def test_two_targets_at_1p5_beamwidths_are_resolved(isk) -> None:
    half = 0.75 * isk.beamwidth_deg
    m = isk.preprocess(_frame(isk, [(0.6, -half, 0.0), (0.7, half, 0.0)], equal_power=True))
    row = m.values[np.argmin(np.abs(m.elevation_deg))]
    peaks = [j for j in range(1, len(row) - 1) if row[j] > row[j - 1] and row[j] >= row[j + 1]]
    strong = [j for j in peaks if row[j] > row.max() - 3]
    assert len(strong) == 2
    between = row[strong[0] : strong[1] + 1].min()
    assert row[strong].min() - between > 1.0  # a real dip between them


def test_range_gate_excludes_the_wall() -> None:
    radar = SENSORS.build("mmwave", board="iwr6843isk", n_chirps=2, min_range_m=0.25, max_range_m=1.0)
    wall = _frame(radar, [(2.5, 20.0, 0.0)])
    table = _frame(radar, [(0.6, -20.0, 0.0)])
    paz, _, _, _ = _peak(radar.preprocess(wall * 30 + table))  # a much stronger wall behind the gate
    assert abs(paz + 20.0) <= np.diff(radar.azimuth_deg)[0]


def _boxed(material: str | None) -> Scene:
    item = SceneObject("item", "disc", 0.0, 0.0, (0.02, 0.02), 0.05, radar_amplitude=1.0)
    box = SceneObject("box", "rect", 0.0, 0.0, (0.06, 0.06), 0.10, rgb=(120, 80, 50), radar_material=material)
    return Scene("mmwave", (item, box), Gripper(0.0, -0.27, 0.25, 1.0), noise_seed=1)


def test_item_in_cardboard_box_shows_behind_metal_it_does_not() -> None:
    radar = SENSORS.build("mmwave")
    az, el = world_to_angles(np.array([0.0, 0.0, 0.05]), radar.mount_xyz)
    j, i = np.argmin(np.abs(radar.azimuth_deg - az)), np.argmin(np.abs(radar.elevation_deg - el))
    empty = radar.preprocess(radar.simulate(Scene("mmwave", (), Gripper(0, 0, 0, 1)))).values
    open_ = radar.preprocess(radar.simulate(_boxed(None))).values[i, j]
    card = radar.preprocess(radar.simulate(_boxed("cardboard"))).values[i, j]
    metal = radar.preprocess(radar.simulate(_boxed("metal"))).values[i, j]
    assert open_ - card == pytest.approx(2.0, abs=0.1)  # one wall, 1 dB each way
    assert card > np.median(empty) + 20
    assert metal < np.median(empty) + 3


def test_occluder_wall_count() -> None:
    occ = Occluder((-0.1, -0.1, 0.4), (0.1, 0.1, 0.6), "cardboard")
    pts = np.array([[0, 0, 0.5], [0, 0, 0.8], [0, 0, 0.3], [0.5, 0, 0.8]])
    assert occ.walls_crossed(pts).tolist() == [1, 2, 0, 0]
    with pytest.raises(ValueError, match="material"):
        Occluder((0, 0, 0), (1, 1, 1), "glass")


def test_clutter_removal_keeps_a_moving_target(isk) -> None:
    radar = SENSORS.build("mmwave", board="iwr6843isk", n_chirps=4, clutter_removal=True)
    static = _frame(radar, [(0.6, 10.0, 0.0)])
    chirp = np.exp(1j * np.pi / 2 * np.arange(4))[None, None, :, None]  # Doppler phase ramp
    moving = _frame(radar, [(0.8, -25.0, 0.0)]) * chirp
    paz, _, _, _ = _peak(radar.preprocess(static * 10 + moving))
    assert abs(paz + 25.0) <= np.diff(radar.azimuth_deg)[0]


def test_batched_torch_and_numpy_agree(isk) -> None:
    torch = pytest.importorskip("torch")
    raws = np.stack([_frame(isk, [(0.6, a, 5.0)], snr_db=10, seed=k) for k, a in enumerate((-30, 0, 40))])
    batch = isk.maps(raws)
    single = np.stack([isk.preprocess(r).values for r in raws])
    assert np.abs(batch - single).max() < 1e-3
    tt = isk.maps(torch.as_tensor(raws), backend="torch").numpy()
    assert np.abs(tt - batch).max() < 0.01


def test_max_combine_and_per_range_maps(isk) -> None:
    raw = _frame(isk, [(0.6, 0.0, 0.0), (1.2, 30.0, 0.0)])
    per_bin = isk.range_maps(raw)
    assert per_bin.shape == (len(isk.gated_ranges_m), 32, 64)
    mx = SENSORS.build("mmwave", board="iwr6843isk", n_chirps=2, max_range_m=1.5, combine="max")
    assert np.allclose(mx.preprocess(raw).values, per_bin.max(axis=0), atol=1e-3)
