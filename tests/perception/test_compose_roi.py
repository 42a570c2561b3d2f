"""Eq. 3 computed in the mask's bounding box gives exactly the full-frame pixels (omnivla.perception.roi).

Every comparison here is exact (np.array_equal, NaN == NaN): the region path is an optimisation, never a
change of the pixels the policy sees.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest

from omnivla.perception.pipeline import SensorPipeline
from omnivla.perception.representation import compose, mask_box
from omnivla.perception.roi import SensorFrame, compose_masked
from omnivla.perception.segmenter import Segmenter
from omnivla.registry import PROMPTERS, SEGMENTERS, SENSORS
from omnivla.sensors.base import SensorMap
from omnivla.sensors.calibration import RotateCropResize, apply_calibration, load_calibration
from omnivla.sensors.calibration import rotate_crop as calibration_module
from omnivla.sensors.colormaps import _lut_image, apply_colormap

HW = (120, 160)
NAMES = ("thermal", "mmwave", "acoustic")


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


def masks(hw: tuple[int, int]) -> dict[str, np.ndarray]:
    """Mask shapes the region path must handle: empty, full, a box, blobs, border and corner cases."""
    h, w = hw
    yy, xx = np.mgrid[:h, :w]
    box = np.zeros(hw, bool)
    box[h // 4 : h // 2, w // 3 : 3 * w // 4] = True
    pixel = np.zeros(hw, bool)
    pixel[h // 2, w // 2] = True
    corner = np.zeros(hw, bool)
    corner[-1, -1] = True
    return {
        "empty": np.zeros(hw, bool),
        "full": np.ones(hw, bool),
        "box": box,
        "blobs": ((yy - h // 5) ** 2 + (xx - w // 6) ** 2 < (h // 8) ** 2)
        | ((yy - 4 * h // 5) ** 2 + (xx - 5 * w // 6) ** 2 < (h // 6) ** 2),
        "left_edge": xx < 3,
        "top_right": (yy < h // 4) & (xx >= w - w // 5),
        "bottom_row": yy == h - 1,
        "pixel": pixel,
        "corner_pixel": corner,
        "noise": np.random.default_rng(3).random(hw) < 0.02,
    }


def sensor_maps(sensors, seed: int = 0) -> dict[str, SensorMap]:
    rng = np.random.default_rng(seed)
    out = {}
    for name, s in sensors.items():
        stored = rng.standard_normal(s.raw_spec().shape).astype(np.float32)
        if name == "thermal":
            stored = 25.0 + 8.0 * stored
        out[name] = s.preprocess(s.from_storage(stored))
    return out


@pytest.fixture(scope="module")
def sensors():
    return {n: SENSORS.build(n) for n in NAMES}


def full_masked(sensors, maps, rgb, mask, alpha=1.0):
    hw = rgb.shape[:2]
    images = {n: s.colormap(s.calibrate(maps[n], hw)) for n, s in sensors.items()}
    return compose("masked", rgb, images, {n: mask for n in sensors}, alpha)


# ---- calibrations: a region equals the full result's [box] ------------------------------------------------


def boxes(hw: tuple[int, int]) -> list[tuple[slice, slice]]:
    h, w = hw
    rng = np.random.default_rng(7)
    out = [
        (slice(0, h), slice(0, w)),
        (slice(0, 1), slice(0, 1)),
        (slice(h - 1, h), slice(w - 1, w)),
        (slice(0, h), slice(w // 2, w)),
        (slice(h // 3, h // 3 + 5), slice(0, w)),
    ]
    for _ in range(6):
        y0, x0 = rng.integers(0, h), rng.integers(0, w)
        out.append(
            (
                slice(int(y0), int(rng.integers(y0 + 1, h + 1))),
                slice(int(x0), int(rng.integers(x0 + 1, w + 1))),
            )
        )
    return out


SOURCES = {
    "finite": lambda rng, shape: (25 + 8 * rng.standard_normal(shape)).astype(np.float32),
    "nan": lambda rng, shape: np.where(rng.random(shape) < 0.1, np.nan, rng.standard_normal(shape)).astype(
        np.float32
    ),
    "inf": lambda rng, shape: np.where(rng.random(shape) < 0.1, np.inf, rng.standard_normal(shape)).astype(
        np.float32
    ),
}


@pytest.mark.parametrize("source", SOURCES)
@pytest.mark.parametrize(
    "cal",
    [
        RotateCropResize(10.0, (0.0774, -0.0464, 0.8458, 0.9781)),
        RotateCropResize(0.0, (0.1899, 0.1376, 0.902, 0.7983)),
        RotateCropResize(-33.0, (-0.2, 0.1, 1.3, 0.7)),
        RotateCropResize(170.0, (0.0, 0.0, 1.0, 1.0), "nearest"),
    ],
    ids=["thermal", "axis_aligned", "beyond_image", "nearest"],
)
@pytest.mark.parametrize("hw", [HW, (480, 640), (37, 53)])
def test_rotate_crop_resize_region_is_the_full_warp_cut(cal, hw, source) -> None:
    src = SOURCES[source](np.random.default_rng(1), (24, 32))
    full = cal.apply(src, hw)
    for box in boxes(hw):
        region = cal.apply(src, hw, box)
        assert same(region, full[box]), (box, np.nanmax(np.abs(region - full[box])))


def test_region_tables_reproduce_warp_affine_on_random_geometries() -> None:
    """The fixed-point tables are OpenCV's own warpAffine coordinates, for any affine map and size."""
    rng = np.random.default_rng(0)
    for _ in range(40):
        rows, cols = (int(v) for v in rng.integers(3, 60, 2))
        h, w = (int(v) for v in rng.integers(5, 300, 2))
        m = cv2.getRotationMatrix2D(
            (rng.uniform(0, cols), rng.uniform(0, rows)), rng.uniform(-180, 180), rng.uniform(0.05, 3)
        )
        m[:, 2] += rng.uniform(-10, 10, 2)
        src = rng.standard_normal((rows, cols)).astype(np.float32)
        for nearest, interp in ((False, cv2.INTER_LINEAR), (True, cv2.INTER_NEAREST)):
            xy, alpha = calibration_module._warp_affine_tables(m, (h, w), nearest)
            kw = {"borderMode": cv2.BORDER_CONSTANT, "borderValue": 0.0}
            want = cv2.warpAffine(src, m, (w, h), flags=interp | cv2.WARP_INVERSE_MAP, **kw)
            assert same(cv2.remap(src, xy, alpha, interp, **kw), want)


def test_region_falls_back_to_the_full_warp_when_opencv_disagrees(monkeypatch) -> None:
    """An OpenCV build whose warpAffine rounds otherwise: the probe fails, the region is cut from the full
    warp (still exact)."""
    real = calibration_module._warp_affine_tables

    def off_by_one(m, dst_hw, nearest):
        xy, alpha = real(m, dst_hw, nearest)
        return xy, None if alpha is None else (alpha + 1) % 1024

    monkeypatch.setattr(calibration_module, "_warp_affine_tables", off_by_one)
    cal = RotateCropResize(12.345, (0.05, 0.05, 0.95, 0.95))  # fresh geometry: nothing cached
    src = (25 + 8 * np.random.default_rng(2).standard_normal((24, 32))).astype(np.float32)
    assert cal._region_tables(src.shape, HW) is None
    box = (slice(10, 50), slice(20, 90))
    assert same(cal.apply(src, HW, box), cal.apply(src, HW)[box])


def test_projection_and_homography_regions_equal_the_full_result() -> None:
    k = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
    a = np.deg2rad(5.0)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]) @ np.diag([1.0, -1, 1])
    projection = load_calibration(
        {
            "projection": {
                "camera_matrix": k.tolist(),
                "image_hw": [240, 320],
                "rotation": rot.tolist(),
                "translation": [-0.1, 0.0, 0.0],
                "plane": [0, 0, 1, 0.75],
            }
        },
        "mmwave",
    )
    az, el = np.linspace(-20, 20, 32), np.linspace(-15, 15, 16)
    values = np.random.default_rng(4).standard_normal((16, 32)).astype(np.float32)
    angular = SensorMap(values, "dB", "angular", az, el)
    homography = load_calibration(
        {
            "homography": [[9.5, 1.2, 30.0], [-0.8, 10.1, 12.0], [0.0008, 0.0011, 1.0]],
            "sensor_hw": [24, 32],
            "image_hw": [240, 320],
        },
        "thermal",
    )
    pixel = SensorMap(values[:, :24].T.copy(), "degC", "pixel")
    for cal, m in ((projection, angular), (homography, pixel)):
        full = apply_calibration(cal, m, HW)
        assert np.isnan(full).any() and np.isfinite(full).any()  # the FOV edge crosses the frame
        for box in boxes(HW):
            assert same(apply_calibration(cal, m, HW, box), full[box])


def test_bad_boxes_are_rejected() -> None:
    cal = RotateCropResize()
    src = np.zeros((4, 4), np.float32)
    for box in [(slice(5, 5), slice(0, 4)), (slice(0, 4, 2), slice(0, 4)), (slice(0, 4),)]:
        with pytest.raises(ValueError, match="box"):
            cal.apply(src, (8, 8), box)


# ---- colormap: the faster NaN / rounding path colours exactly as before ----------------------------------


def reference_colormap(values, vmin, vmax, name, nan_color):
    """The previous implementation (boolean-index NaN fill, np.rint + astype)."""
    v = np.asarray(values, dtype=np.float32)
    scaled = np.subtract(v, np.float32(vmin), dtype=np.float32)
    np.multiply(scaled, np.float32(255.0 / (vmax - vmin)), out=scaled)
    np.clip(scaled, 0.0, 255.0, out=scaled)
    nan = np.isnan(scaled)
    scaled[nan] = 0.0
    out = cv2.applyColorMap(np.rint(scaled).astype(np.uint8), _lut_image(name))
    out[nan] = np.asarray(nan_color, dtype=np.uint8)
    return out


def test_colormap_matches_the_reference_on_nan_inf_and_half_steps() -> None:
    rng = np.random.default_rng(5)
    values = rng.uniform(-5, 40, (64, 96)).astype(np.float32)
    values[rng.random(values.shape) < 0.1] = np.nan
    values[rng.random(values.shape) < 0.05] = np.inf
    values[rng.random(values.shape) < 0.05] = -np.inf
    values[0, :64] = (np.arange(64, dtype=np.float32) + 0.5) * 30.0 / 255.0  # exact half steps (rounding)
    for name, color in (("inferno", (0, 0, 0)), ("jet", (255, 0, 128)), ("ironbow", (7, 8, 9))):
        assert same(
            apply_colormap(values, 0.0, 30.0, name, color), reference_colormap(values, 0.0, 30.0, name, color)
        )
        region = values[5:40, 17:90]  # non-contiguous, any size
        assert same(
            apply_colormap(region, 0.0, 30.0, name, color), reference_colormap(region, 0.0, 30.0, name, color)
        )


# ---- sensors and eq. 3 -----------------------------------------------------------------------------------


def test_calibrated_sensors_compute_regions_and_others_fall_back(sensors) -> None:
    box = (slice(3, 20), slice(5, 31))
    for s in sensors.values():
        assert callable(getattr(s, "image_region", None)) and s.region_is_exact()
    peak = SENSORS.build("mmwave", dynamic_range_db=20.0, reference_db="peak")
    assert (
        not peak.region_is_exact()
        and peak.image_region(sensor_maps({"mmwave": peak})["mmwave"], HW, box) is None
    )
    assert SENSORS.build("mmwave", dynamic_range_db=20.0, reference_db=5.0).region_is_exact()
    thermal_cls = type(sensors["thermal"])

    class Replaced(thermal_cls):
        def calibrate(self, sensor_map, image_hw):
            return super().calibrate(sensor_map, image_hw) + 1.0

    replaced = Replaced()
    assert not replaced.region_is_exact()
    assert replaced.image_region(sensor_maps({"thermal": replaced})["thermal"], HW, box) is None
    frame = SensorFrame(replaced, sensor_maps({"thermal": replaced})["thermal"], HW)
    assert same(
        frame.region(box), replaced.colormap(replaced.calibrate(frame.map, HW))[box]
    )  # full image cut


@pytest.mark.parametrize("hw", [HW, (480, 640)])
def test_compose_masked_equals_full_frame_eq3_on_every_mask_shape(sensors, hw) -> None:
    maps = sensor_maps(sensors)
    rgb = np.random.default_rng(1).integers(0, 256, (*hw, 3), dtype=np.uint8)
    for label, mask in masks(hw).items():
        for alpha in (1.0, 0.4, {"thermal": 1.0, "mmwave": 0.0, "acoustic": 0.7}):
            frames = {n: SensorFrame(s, maps[n], hw) for n, s in sensors.items()}
            got = compose_masked(rgb, frames, {n: mask for n in sensors}, alpha)
            want = full_masked(sensors, maps, rgb, mask, alpha)
            assert set(got) == set(want)
            for n in want:
                assert same(got[n], want[n]), (label, alpha, n)
        if not mask.any():
            assert all(same(v, rgb) for v in got.values())


def test_regions_cover_nan_outside_the_fov_and_nonfinite_sources(sensors) -> None:
    """Thermal's crop reaches beyond the sensor image (NaN -> nan_color) and a source with +inf / NaN takes
    the normalised path: the region still gives the full frame's pixels."""
    thermal = sensors["thermal"]
    values = (25 + 8 * np.random.default_rng(6).standard_normal((24, 32))).astype(np.float32)
    values[3, 4], values[10, 20], values[0, :5] = np.inf, np.nan, -np.inf
    raw_map = SensorMap(values, "degC", "pixel")  # not preprocessed: the calibration sees the non-finite
    rgb = np.zeros((*HW, 3), np.uint8)
    full_aligned = thermal.calibrate(raw_map, HW)
    assert np.isnan(full_aligned[0]).any()  # top rows lie outside the thermal FOV
    for label, mask in masks(HW).items():
        got = compose_masked(rgb, {"thermal": SensorFrame(thermal, raw_map, HW)}, {"thermal": mask})
        want = compose("masked", rgb, {"thermal": thermal.colormap(full_aligned)}, {"thermal": mask})
        assert same(got["thermal"], want["thermal"]), label


def test_peak_colormap_and_replaced_methods_cut_the_full_image(sensors) -> None:
    peak = SENSORS.build("mmwave", dynamic_range_db=20.0, reference_db="peak")
    m = sensor_maps({"mmwave": peak})["mmwave"]
    rgb = np.zeros((*HW, 3), np.uint8)
    mask = masks(HW)["box"]
    got = compose_masked(rgb, {"mmwave": SensorFrame(peak, m, HW)}, {"mmwave": mask})
    want = compose("masked", rgb, {"mmwave": peak.colormap(peak.calibrate(m, HW))}, {"mmwave": mask})
    assert same(got["mmwave"], want["mmwave"])


class HookSensor:
    """A third-party sensor that computes regions itself (``image_region``)."""

    registry_name = "hook"

    def __init__(self) -> None:
        self.regions: list = []

    def calibrate(self, sensor_map, image_hw):
        return np.broadcast_to(np.arange(image_hw[1], dtype=np.float32), image_hw).copy()

    def colormap(self, aligned):
        return np.repeat((aligned % 256).astype(np.uint8)[..., None], 3, axis=2)

    def image_region(self, sensor_map, image_hw, box):
        self.regions.append(box)
        return self.colormap(self.calibrate(sensor_map, image_hw))[box]


def test_sensor_hook_computes_the_region() -> None:
    s = HookSensor()
    rgb = np.zeros((*HW, 3), np.uint8)
    mask = masks(HW)["blobs"]
    got = compose_masked(rgb, {"hook": SensorFrame(s, None, HW)}, {"hook": mask})
    assert s.regions == [mask_box(mask)]
    assert same(
        got["hook"],
        compose("masked", rgb, {"hook": s.colormap(s.calibrate(None, HW))}, {"hook": mask})["hook"],
    )


def test_compose_masked_checks_like_compose(sensors) -> None:
    maps = sensor_maps(sensors)
    rgb = np.zeros((*HW, 3), np.uint8)
    frames = {"thermal": SensorFrame(sensors["thermal"], maps["thermal"], HW)}
    with pytest.raises(KeyError, match="no mask for sensor 'thermal'"):
        compose_masked(rgb, frames, {})
    with pytest.raises(ValueError, match="mask 'thermal' must be bool"):
        compose_masked(rgb, frames, {"thermal": np.ones(HW, np.uint8)})
    with pytest.raises(ValueError, match="alpha must be in"):
        compose_masked(rgb, frames, {"thermal": np.ones(HW, bool)}, 1.5)
    with pytest.raises(ValueError, match="calibrated for"):
        compose_masked(np.zeros((60, 80, 3), np.uint8), frames, {"thermal": np.ones((60, 80), bool)})


# ---- the pipeline ----------------------------------------------------------------------------------------


class Fixed(Segmenter):
    registry_name = "fixed"

    def __init__(self, mask) -> None:
        self.mask = mask

    def segment(self, rgb, phrases, observation=None):
        return self.mask


def pipeline(segmenter, mode="masked") -> SensorPipeline:
    return SensorPipeline(
        sensors={n: SENSORS.build(n) for n in NAMES},
        mode=mode,
        segmenter=segmenter,
        prompter=PROMPTERS.build("static", phrases={n: ["drink can"] for n in NAMES}),
        alpha=1.0,
        rgb_key="observation.images.top",
    )


def raw_frame(pipe, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    out = {}
    for n, s in pipe.sensors.items():
        stored = rng.standard_normal(s.raw_spec().shape).astype(np.float32)
        out[n] = s.from_storage(25.0 + 8.0 * stored if n == "thermal" else stored)
    return out


def count_calibrate(monkeypatch, pipe) -> list[str]:
    """Record full-frame calibrate calls (the shared base method, so the sensors stay CalibratedSensors)."""
    from omnivla.sensors.calibrated import CalibratedSensor

    calls: list[str] = []
    original = CalibratedSensor.calibrate
    names = {id(s): n for n, s in pipe.sensors.items()}

    @functools.wraps(original)
    def calibrate(self, sensor_map, image_hw):
        calls.append(names.get(id(self), "?"))
        return original(self, sensor_map, image_hw)

    monkeypatch.setattr(CalibratedSensor, "calibrate", calibrate)
    return calls


def test_images_use_regions_and_match_full_renders(monkeypatch) -> None:
    mask = masks(HW)["blobs"]
    pipe = pipeline(Fixed(mask))
    rgb = np.random.default_rng(1).integers(0, 256, (*HW, 3), dtype=np.uint8)
    raw = raw_frame(pipe)
    calls = count_calibrate(monkeypatch, pipe)
    full = pipe.render(rgb, raw, "task")
    assert sorted(calls) == sorted(NAMES)  # full_maps (the default): every full map up front
    calls.clear()
    images = pipe.images(rgb, raw, "task")
    assert calls == []  # no full-frame calibration: regions only
    assert set(images) == set(NAMES) and all(same(images[n], full.masked[n]) for n in NAMES)
    lazy = pipe.render(rgb, raw, "task", full_maps=False)
    assert calls == []
    for n, s in pipe.sensors.items():  # the full maps are still there, computed on lookup
        assert same(lazy.aligned[n], full.aligned[n]) and same(lazy.raw[n], full.raw[n])
        assert same(lazy.raw[n], s.colormap(s.calibrate(s.preprocess(raw[n]), HW)))
    assert sorted(calls) == sorted(NAMES * 2)  # one per sensor for .aligned, and the check's own calls


def test_sensor_segmenter_gets_the_full_calibrated_map_lazily() -> None:
    pipe = pipeline(SEGMENTERS.build("sensor", thresholds={"thermal": 30.0, "mmwave": 0.0, "acoustic": 0.0}))
    rgb = np.full((*HW, 3), 90, np.uint8)
    raw = raw_frame(pipe, seed=2)
    full = pipe.render(rgb, raw, "task")
    images = pipe.images(rgb, raw, "task")
    assert any(full.masks[n].any() and not full.masks[n].all() for n in NAMES)
    assert all(same(images[n], full.masked[n]) for n in NAMES)


def test_raw_mode_is_unchanged() -> None:
    pipe = pipeline(Fixed(np.zeros(HW, bool)), mode="raw")
    rgb = np.zeros((*HW, 3), np.uint8)
    raw = raw_frame(pipe, seed=3)
    images = pipe.images(rgb, raw, "task")
    for n, s in pipe.sensors.items():
        assert same(images[n], s.colormap(s.calibrate(s.preprocess(raw[n]), HW)))


def test_render_batch_lazy_and_full_agree_over_frames() -> None:
    pipe = pipeline(SEGMENTERS.build("boxes", boxes=[[0.1, 0.2, 0.4, 0.6], [0.7, 0.0, 1.0, 0.3]]))
    rgbs = [np.random.default_rng(i).integers(0, 256, (*HW, 3), dtype=np.uint8) for i in range(3)]
    raws = [raw_frame(pipe, seed=i) for i in range(3)]
    full = pipe.render_batch(rgbs, raws, ["t"] * 3)
    lazy = pipe.render_batch(rgbs, raws, ["t"] * 3, full_maps=False)
    for f, z in zip(full, lazy, strict=True):
        assert all(same(f.masked[n], z.masked[n]) and same(f.masks[n], z.masks[n]) for n in NAMES)
