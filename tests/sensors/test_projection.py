"""Homography fitting (and its CLI) and the physical angular projection into the RGB frame."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from omnivla.calibrate import main as calibrate_main
from omnivla.sensors.base import SensorMap
from omnivla.sensors.calibration import CalibrationError, load_calibration
from omnivla.sensors.projection import AngularProjection, fit_homography

H_TRUE = np.array([[9.5, 1.2, 30.0], [-0.8, 10.1, 12.0], [0.0008, 0.0011, 1.0]])


def _apply(h, pts):
    p = np.hstack([pts, np.ones((len(pts), 1))]) @ h.T
    return p[:, :2] / p[:, 2:]


def test_homography_fit_recovers_the_matrix() -> None:
    src = np.array([[0, 0], [31, 0], [31, 23], [0, 23], [15, 11], [7, 19]], float)
    m, err = fit_homography(src, _apply(H_TRUE, src))
    assert np.allclose(m, H_TRUE, rtol=1e-6, atol=1e-8) and err.max() < 1e-4
    with pytest.raises(CalibrationError, match=">= 4"):
        fit_homography(src[:3], src[:3])


def test_cli_writes_a_loadable_calibration(tmp_path, capsys) -> None:
    src = np.array([[0, 0], [31, 0], [31, 23], [0, 23], [15, 11]], float)
    pairs = np.hstack([src, _apply(H_TRUE, src)]).tolist()
    points = tmp_path / "points.yaml"
    points.write_text(yaml.safe_dump({"sensor_hw": [24, 32], "image_hw": [240, 320], "pairs": pairs}))
    out = tmp_path / "cal.yaml"
    assert calibrate_main([str(points), "-o", str(out), "--sensor", "thermal"]) == 0
    assert "reprojection error rms" in capsys.readouterr().out
    cal = load_calibration(out, "thermal")
    img = np.zeros((24, 32), np.float32)
    img[11, 15] = 1.0
    aligned = cal.apply(img, (240, 320))
    v, u = np.unravel_index(np.nanargmax(aligned), aligned.shape)
    want = _apply(H_TRUE, np.array([[15.0, 11.0]]))[0]
    assert abs(u - want[0]) <= 1.5 and abs(v - want[1]) <= 1.5
    assert np.isnan(aligned[0, 0])  # outside the sensor image
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"sensor_hw": [24, 32], "image_hw": [240, 320], "pairs": pairs[:3]}))
    assert calibrate_main([str(bad), "-o", str(out)]) == 2


def _rig():
    """RGB camera 0.8 m above the table looking down; sensor 10 cm to the right, tilted 5° about y."""
    k = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
    a = np.deg2rad(5.0)
    rot_y = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    flip = np.diag([1.0, -1.0, 1.0])  # camera y down -> sensor y up
    rot = rot_y @ flip
    t = np.array([-0.1, 0.0, 0.0])
    cal = {
        "projection": {
            "camera_matrix": k.tolist(),
            "image_hw": [240, 320],
            "rotation": rot.tolist(),
            "translation": t.tolist(),
            "plane": [0, 0, 1, 0.75],
        }
    }
    return k, rot, t, load_calibration(cal, "mmwave")


def test_projection_maps_a_3d_point_to_its_pixel() -> None:
    k, rot, t, cal = _rig()
    assert isinstance(cal, AngularProjection)
    p_cam = np.array([0.12, -0.05, 0.75])  # a point on the table plane z = 0.75 (camera frame)
    uvw = k @ p_cam
    u, v = uvw[:2] / uvw[2]
    s = rot @ p_cam + t
    az = np.degrees(np.arctan2(s[0], s[2]))
    el = np.degrees(np.arctan2(s[1], np.hypot(s[0], s[2])))
    az_grid, el_grid = np.linspace(-40, 40, 321), np.linspace(-30, 30, 241)
    gauss = np.exp(-((az_grid[None] - az) ** 2 + (el_grid[:, None] - el) ** 2) / 0.5)
    m = SensorMap(gauss.astype(np.float32), "dB", "angular", az_grid, el_grid)
    aligned = cal.apply_map(m, (240, 320))
    pv, pu = np.unravel_index(np.nanargmax(aligned), aligned.shape)
    assert abs(pu - u) <= 1.0 and abs(pv - v) <= 1.0
    # half-size image: same physical point, half the pixel coordinates (pixel-centre convention)
    small = cal.apply_map(m, (120, 160))
    sv, su = np.unravel_index(np.nanargmax(small), small.shape)
    assert abs(su - (u + 0.5) / 2 + 0.5) <= 1.0 and abs(sv - (v + 0.5) / 2 + 0.5) <= 1.0


def test_projection_is_nan_outside_the_fov() -> None:
    _, _, _, cal = _rig()
    az, el = np.linspace(-10, 10, 21), np.linspace(-10, 10, 21)
    m = SensorMap(np.zeros((21, 21), np.float32), "dB", "angular", az, el)
    aligned = cal.apply_map(m, (240, 320))
    azs, els = cal.directions((240, 320))
    inside = (np.abs(azs) < 9.5) & (np.abs(els) < 9.5)
    assert np.all(aligned[inside] == 0) and np.all(np.isnan(aligned[(np.abs(azs) > 10.6)]))
    with pytest.raises(CalibrationError, match="projection.rotation"):
        load_calibration(
            {
                "projection": {
                    "camera_matrix": np.eye(3).tolist(),
                    "image_hw": [2, 2],
                    "rotation": (2 * np.eye(3)).tolist(),
                    "translation": [0, 0, 0],
                    "plane": [0, 0, 1, 1],
                }
            },
            "mmwave",
        )
