"""The paper's one-time calibration: rotate the sensor image, crop the box the RGB camera sees, resize.

Format (a YAML mapping, or the same as a dict)::

    rotation_deg: 10.0                # counter-clockwise (as displayed, rows down) about the image centre
    crop: [x0, y0, x1, y1]            # box in the ROTATED sensor image, in FRACTIONS of its width/height
    interpolation: linear             # optional: linear | nearest

Fractions make one calibration valid for any sensor resolution (a 24x32 and a 120x160 thermal camera of the
same optics share it). x0/y0 is the box's top-left edge, x1/y1 its bottom-right edge (0 = left/top edge
of the image, 1 = right/bottom edge). The box may extend beyond [0, 1] when the RGB camera sees more than
the sensor: those RGB pixels, and every RGB pixel whose source point falls outside the sensor image, are
NaN. The rotation never clips: only the sensor image's own border limits the field of view.

rotate + crop + resize are composed into one affine map, so the image is resampled once; a validity mask
is warped alongside (normalised interpolation), so NaN never bleeds into valid pixels.

A calibration file may hold one calibration, or one per sensor keyed by sensor name::

    thermal: {rotation_deg: 10.0, crop: [0.1, 0.05, 0.9, 0.95]}
    mmwave:  {rotation_deg: 0.0,  crop: [0.2, 0.2, 0.8, 0.8]}

Two more forms (omnivla.sensors.projection), told apart by their key:

    homography: [[h00, h01, h02], [h10, h11, h12], [h20, h21, h22]]   # sensor (col, row) -> RGB (u, v)
    sensor_hw: [rows, cols]          # sizes the homography was fitted for (rescaled for other sizes)
    image_hw: [H, W]
    interpolation: linear            # optional

    projection:                      # angular maps only: each RGB pixel's ray -> the sensor's (az, el)
      camera_matrix: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]   # RGB intrinsics (OpenCV: x right, y down)
      image_hw: [H, W]               # size the intrinsics are for (rescaled for other sizes)
      rotation: [[...], [...], [...]]  # R, camera -> sensor frame: X_sensor = R X_camera + t (orthonormal;
                                     # det -1 when it flips y: DESIGN.md's sensor frame is left-handed)
      translation: [tx, ty, tz]      # t, metres
      plane: [nx, ny, nz, d]         # working plane (the table) in camera coordinates: n . X = d

``python -m omnivla.calibrate`` fits a homography from point pairs and writes the first form. The
homography and rotate/crop forms act on the displayed sensor image (angular maps flipped elevation-up).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from omnivla.config_utils import plain
from omnivla.paths import user_path

FIELDS = ("rotation_deg", "crop", "interpolation")
_INTERPOLATION = {"linear": cv2.INTER_LINEAR, "nearest": cv2.INTER_NEAREST}


#: a region of the RGB frame: (rows, cols) slices with integer bounds inside the frame and step 1
Box = tuple[slice, slice]

# cv2.warpAffine's fixed-point constants (imgwarp.cpp): AB_BITS fractional bits, INTER_BITS of them kept
_AB_BITS, _INTER_BITS = 10, 5
_INTER_TAB = 1 << _INTER_BITS


def check_box(box: Box, hw: tuple[int, int]) -> Box:
    """``box`` as (rows, cols) slices with explicit, non-empty bounds inside an (H, W) frame."""
    if len(box) != 2 or not all(isinstance(s, slice) for s in box):
        raise ValueError(f"box must be (rows, cols) slices, got {box!r}")
    out = []
    for s, n in zip(box, hw, strict=True):
        start, stop, step = s.indices(n)
        if step != 1 or stop <= start:
            raise ValueError(f"box {box!r} must be a non-empty region of step 1 inside {tuple(hw)}")
        out.append(slice(start, stop))
    return out[0], out[1]


def box_is_full(box: Box, hw: tuple[int, int]) -> bool:
    rows, cols = check_box(box, hw)
    return rows == slice(0, hw[0]) and cols == slice(0, hw[1])


def _warp_affine_tables(
    m: np.ndarray, dst_hw: tuple[int, int], nearest: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """(CV_16SC2 coordinates, CV_16UC1 interpolation indices) as cv2.warpAffine computes them for an inverse
    map ``m``: per pixel, int(round(m0 * x * 1024)) + int(round((m1 * y + m2) * 1024)) + rounding offset,
    kept to 1/32 pixel (to 1 pixel for nearest)."""
    h, w = dst_hw
    scale = float(1 << _AB_BITS)
    x, y = np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)
    half = (1 << _AB_BITS) // 2 if nearest else (1 << _AB_BITS) // _INTER_TAB // 2
    cx = np.rint(m[0, 0] * x * scale).astype(np.int64)
    cy = np.rint(m[1, 0] * x * scale).astype(np.int64)
    rx = np.rint((m[0, 1] * y + m[0, 2]) * scale).astype(np.int64) + half
    ry = np.rint((m[1, 1] * y + m[1, 2]) * scale).astype(np.int64) + half
    shift = _AB_BITS if nearest else _AB_BITS - _INTER_BITS
    big_x = (rx[:, None] + cx[None, :]) >> shift
    big_y = (ry[:, None] + cy[None, :]) >> shift
    if nearest:
        return np.stack([big_x, big_y], -1).clip(-32768, 32767).astype(np.int16), None
    xy = np.stack([big_x >> _INTER_BITS, big_y >> _INTER_BITS], -1).clip(-32768, 32767).astype(np.int16)
    alpha = ((big_y & (_INTER_TAB - 1)) * _INTER_TAB + (big_x & (_INTER_TAB - 1))).astype(np.uint16)
    return xy, alpha


#: least share of a resampled pixel's interpolation support that must lie on valid (finite) sensor pixels
MIN_SUPPORT = 0.5 - 1e-4


def normalised_warp(src: np.ndarray, warp: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """NaN-aware resampling: ``warp`` (a float32 image -> its resampled float32 image) applied to the finite
    values (NaN/Inf as 0) and to their validity mask; each output pixel is their ratio where at least
    :data:`MIN_SUPPORT` of its support is valid, else NaN. NaN never bleeds into valid pixels."""
    valid = np.isfinite(src).astype(np.float32)
    num = np.where(valid > 0, src, 0.0).astype(np.float32)
    num_w = warp(num)
    den_w = warp(valid)
    out = np.full(num_w.shape, np.nan, dtype=np.float32)
    ok = den_w >= MIN_SUPPORT
    out[ok] = num_w[ok] / den_w[ok]
    return out


class CalibrationError(ValueError):
    """An invalid or missing calibration field; the message names the source (file) and the field."""


class CalibrationFileNotFoundError(CalibrationError, FileNotFoundError):
    """The calibration file does not exist (catchable as FileNotFoundError or CalibrationError)."""


@dataclass(frozen=True)
class RotateCropResize:
    """Maps a sensor image (rows, cols) into the RGB frame (H, W): rotate, crop a fractional box, resize."""

    rotation_deg: float = 0.0
    crop: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    interpolation: str = "linear"

    def __post_init__(self) -> None:
        _check_rotation(self.rotation_deg, "calibration")
        object.__setattr__(self, "crop", _check_crop(self.crop, "calibration"))
        _check_interpolation(self.interpolation, "calibration")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "calibration") -> RotateCropResize:
        """Build from a mapping; errors name ``source`` (e.g. the file and sensor) and the offending field."""
        if not isinstance(data, Mapping):
            raise CalibrationError(
                f"{source}: expected a mapping with fields {FIELDS}, got {type(data).__name__}"
            )
        unknown = sorted(set(map(str, data)) - set(FIELDS))
        if unknown:
            raise CalibrationError(f"{source}: unknown field(s) {unknown}; allowed fields: {list(FIELDS)}")
        if "crop" not in data:
            raise CalibrationError(f"{source}: field 'crop' is missing (expected [x0, y0, x1, y1] fractions)")
        rotation = data.get("rotation_deg", 0.0)
        interpolation = data.get("interpolation", "linear")
        return cls(
            rotation_deg=_check_rotation(rotation, source),
            crop=_check_crop(data["crop"], source),
            interpolation=_check_interpolation(interpolation, source),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "rotation_deg": self.rotation_deg,
            "crop": list(self.crop),
            "interpolation": self.interpolation,
        }

    def inverse_matrix(self, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
        """2x3 affine taking an RGB pixel (u, v) to the sensor pixel (col, row) it samples (pixel centres)."""
        rows, cols = src_hw
        h, w = dst_hw
        x0, y0, x1, y1 = self.crop
        # dst pixel centre -> fraction inside the crop box -> pixel in the rotated sensor image.
        a = np.array(
            [
                [(x1 - x0) * cols / w, 0.0, (x0 + 0.5 * (x1 - x0) / w) * cols - 0.5],
                [0.0, (y1 - y0) * rows / h, (y0 + 0.5 * (y1 - y0) / h) * rows - 0.5],
                [0.0, 0.0, 1.0],
            ]
        )
        # rotated -> source: inverse of cv2's counter-clockwise rotation about the image centre.
        rot = np.vstack(
            [cv2.getRotationMatrix2D(((cols - 1) / 2, (rows - 1) / 2), self.rotation_deg, 1.0), [0, 0, 1]]
        )
        return (np.linalg.inv(rot) @ a)[:2]

    def sensor_to_rgb(
        self, col: float, row: float, src_hw: tuple[int, int], dst_hw: tuple[int, int]
    ) -> tuple[float, float]:
        """Where sensor pixel (col, row) lands in the RGB frame, as (u, v) pixel coordinates."""
        m = np.vstack([self.inverse_matrix(src_hw, dst_hw), [0, 0, 1]])
        u, v, _ = np.linalg.solve(m, np.array([col, row, 1.0]))
        return float(u), float(v)

    def apply(self, values: np.ndarray, image_hw: tuple[int, int], box: Box | None = None) -> np.ndarray:
        """Sensor image (rows, cols) -> float32 (H, W) in the RGB frame, NaN outside the sensor's FOV.

        ``box`` (row and column slices of the RGB frame) computes that region only, bit for bit equal to
        ``apply(values, image_hw)[box]``: eq. 3 needs the sensor image inside the mask's bounding box only.
        """
        src = np.asarray(values, dtype=np.float32)
        if src.ndim != 2:
            raise ValueError(f"calibration input must be 2-D (rows, cols), got shape {src.shape}")
        h, w = (int(image_hw[0]), int(image_hw[1]))
        box = None if box is None else check_box(box, (h, w))
        interp = _INTERPOLATION[self.interpolation]
        tables = None if box is None or box_is_full(box, (h, w)) else self._region_tables(src.shape, (h, w))
        if tables is not None:
            xy, alpha = tables[0][box], None if tables[1] is None else tables[1][box]

            def warp(image: np.ndarray) -> np.ndarray:
                return cv2.remap(image, xy, alpha, interp, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)

        else:
            m = self.inverse_matrix(src.shape, (h, w))
            kw = {
                "flags": interp | cv2.WARP_INVERSE_MAP,
                "borderMode": cv2.BORDER_CONSTANT,
                "borderValue": 0.0,
            }

            def warp(image: np.ndarray) -> np.ndarray:
                out = cv2.warpAffine(image, m, (w, h), **kw)
                return out if box is None else np.ascontiguousarray(out[box])

        if np.isfinite(src).all():  # the usual case (preprocess replaces NaN): one warp, cached support
            out = warp(src)
            support = self._inverse_support(src.shape, (h, w))
            return np.multiply(out, support if box is None else support[box], out=out)
        return normalised_warp(src, warp)

    @functools.lru_cache(maxsize=16)  # noqa: B019  (instances are frozen, hashable and few)
    def _region_tables(
        self, src_hw: tuple[int, int], dst_hw: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray | None] | None:
        """cv2.remap fixed-point tables reproducing cv2.warpAffine's per-pixel source coordinates; None when
        this OpenCV build's warpAffine gives other pixels (then a region is cut from the full warp).

        warpAffine rounds each pixel's source coordinate to 1/32 pixel from the absolute (x, y); a warp of
        the region with a shifted translation rounds differently (up to ~1 degC apart on noisy frames), but
        slices of these tables give exactly the full warp's pixels. Checked once per geometry on a probe.
        """
        h, w = dst_hw
        m = self.inverse_matrix(src_hw, dst_hw)
        nearest = self.interpolation == "nearest"
        xy, alpha = _warp_affine_tables(m, dst_hw, nearest)
        probe = np.random.default_rng(0).standard_normal(src_hw).astype(np.float32)
        interp = _INTERPOLATION[self.interpolation]
        kw = {"borderMode": cv2.BORDER_CONSTANT, "borderValue": 0.0}
        expected = cv2.warpAffine(probe, m, (w, h), flags=interp | cv2.WARP_INVERSE_MAP, **kw)
        if not np.array_equal(cv2.remap(probe, xy, alpha, interp, **kw), expected):
            return None
        xy.setflags(write=False)
        if alpha is not None:
            alpha.setflags(write=False)
        return xy, alpha

    @functools.lru_cache(maxsize=64)  # noqa: B019  (instances are frozen, hashable and few)
    def _inverse_support(self, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
        """1 / (warped all-valid image) where it is >= 0.5, NaN elsewhere: the normaliser of :meth:`apply`
        for a fully finite source, which depends on the geometry only."""
        h, w = dst_hw
        m = self.inverse_matrix(src_hw, dst_hw)
        flags = _INTERPOLATION[self.interpolation] | cv2.WARP_INVERSE_MAP
        den = cv2.warpAffine(
            np.ones(src_hw, np.float32), m, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT
        )
        inv = np.full((h, w), np.nan, dtype=np.float32)
        ok = den >= MIN_SUPPORT
        inv[ok] = 1.0 / den[ok]
        inv.setflags(write=False)
        return inv


def load_calibration(path_or_dict: Any, sensor_name: str) -> Any:
    """A calibration (RotateCropResize, Homography or AngularProjection) from a dict, an instance, or a YAML
    file (one calibration or one per sensor)."""
    from omnivla.sensors.projection import AngularProjection, Homography

    if isinstance(path_or_dict, RotateCropResize | Homography | AngularProjection):
        return path_or_dict
    if isinstance(path_or_dict, Mapping):
        return _select(plain(path_or_dict), sensor_name, f"calibration for sensor '{sensor_name}'")
    if not isinstance(path_or_dict, str | Path):
        raise CalibrationError(
            f"calibration for sensor '{sensor_name}' must be a dict or a YAML file path, "
            f"got {type(path_or_dict).__name__}"
        )
    path = Path(user_path(path_or_dict, f"calibration for sensor '{sensor_name}'"))
    where = f"calibration file '{path}' (sensor '{sensor_name}')"
    if not path.is_file():
        raise CalibrationFileNotFoundError(f"{where}: file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CalibrationError(f"{where}: not valid YAML: {exc}") from None
    if not isinstance(data, Mapping):
        raise CalibrationError(f"{where}: expected a YAML mapping, got {type(data).__name__}")
    return _select(data, sensor_name, where)


def _select(data: Mapping[str, Any], sensor_name: str, where: str) -> Any:
    if sensor_name in data and isinstance(data[sensor_name], Mapping):
        return _build(data[sensor_name], f"{where}, entry '{sensor_name}'")
    if any(k in data for k in (*FIELDS, "homography", "projection")):
        return _build(data, where)
    raise CalibrationError(
        f"{where}: no calibration for sensor '{sensor_name}': field 'crop' is missing "
        f"(top-level keys: {sorted(map(str, data))})"
    )


def _build(data: Mapping[str, Any], where: str) -> Any:
    from omnivla.sensors.projection import AngularProjection, Homography

    if "homography" in data:
        return Homography.from_dict(plain(data), where)
    if "projection" in data:
        return AngularProjection.from_dict(plain(data), where)
    return RotateCropResize.from_dict(data, where)


def apply_calibration(
    calibration: Any, sensor_map: Any, image_hw: tuple[int, int], box: Box | None = None
) -> Any:
    """A SensorMap into the RGB frame: angular projection, or the raster forms on the displayed image.

    ``box`` computes only that region of the frame (equal to the full result's ``[box]``)."""
    region = {} if box is None else {"box": box}  # calibrations without regions keep working
    if hasattr(calibration, "apply_map"):
        return calibration.apply_map(sensor_map, image_hw, **region)
    values = sensor_map.values[::-1] if sensor_map.kind == "angular" else sensor_map.values
    return calibration.apply(values, image_hw, **region)


def _number(value: Any, field: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise CalibrationError(f"{source}: field '{field}' must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise CalibrationError(f"{source}: field '{field}' must be finite, got {value!r}")
    return float(value)


def _check_rotation(value: Any, source: str) -> float:
    return _number(value, "rotation_deg", source)


def _check_crop(value: Any, source: str) -> tuple[float, float, float, float]:
    value = plain(value)
    if not isinstance(value, list | tuple) or len(value) != 4:
        raise CalibrationError(f"{source}: field 'crop' must be [x0, y0, x1, y1] (fractions), got {value!r}")
    x0, y0, x1, y1 = (_number(v, "crop", source) for v in value)
    if not (x1 > x0 and y1 > y0):
        raise CalibrationError(f"{source}: field 'crop' needs x1 > x0 and y1 > y0, got {[x0, y0, x1, y1]}")
    return (x0, y0, x1, y1)


def _check_interpolation(value: Any, source: str) -> str:
    if value not in _INTERPOLATION:
        raise CalibrationError(
            f"{source}: field 'interpolation' must be one of {sorted(_INTERPOLATION)}, got {value!r}"
        )
    return str(value)
