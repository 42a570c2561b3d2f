"""Reading a calibration (a dict, an instance or a YAML file) and applying it: one table tells the forms apart
by their key."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

from omnivla.config_utils import plain
from omnivla.paths import user_path
from omnivla.sensors.calibration.angular import AngularProjection
from omnivla.sensors.calibration.common import (
    Box,
    Calibration,
    CalibrationError,
    CalibrationFileNotFoundError,
)
from omnivla.sensors.calibration.homography import Homography
from omnivla.sensors.calibration.rotate_crop import FIELDS, RotateCropResize

#: the key that names a form -> its parser; a mapping with none of them is rotate + crop + resize
FORMS: dict[str, Callable[[Mapping[str, Any], str], Any]] = {
    "homography": lambda data, where: Homography.from_dict(plain(data), where),
    "projection": lambda data, where: AngularProjection.from_dict(plain(data), where),
}
CALIBRATION_TYPES = (RotateCropResize, Homography, AngularProjection)


def load_calibration(path_or_dict: Any, sensor_name: str) -> Calibration:
    """A calibration (RotateCropResize, Homography or AngularProjection) from a dict, an instance, or a YAML
    file (one calibration or one per sensor)."""
    if isinstance(path_or_dict, CALIBRATION_TYPES):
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


def _select(data: Mapping[str, Any], sensor_name: str, where: str) -> Calibration:
    if sensor_name in data and isinstance(data[sensor_name], Mapping):
        return _build(data[sensor_name], f"{where}, entry '{sensor_name}'")
    if any(k in data for k in (*FIELDS, *FORMS)):
        return _build(data, where)
    raise CalibrationError(
        f"{where}: no calibration for sensor '{sensor_name}': field 'crop' is missing "
        f"(top-level keys: {sorted(map(str, data))})"
    )


def _build(data: Mapping[str, Any], where: str) -> Calibration:
    form = next((key for key in FORMS if key in data), None)
    return FORMS[form](data, where) if form else RotateCropResize.from_dict(data, where)


def apply_calibration(
    calibration: Calibration, sensor_map: Any, image_hw: tuple[int, int], box: Box | None = None
) -> Any:
    """A SensorMap into the RGB frame: angular projection, or the raster forms on the displayed image.

    ``box`` computes only that region of the frame (equal to the full result's ``[box]``)."""
    region = {} if box is None else {"box": box}  # calibrations without regions keep working
    if hasattr(calibration, "apply_map"):
        return calibration.apply_map(sensor_map, image_hw, **region)
    values = sensor_map.values[::-1] if sensor_map.kind == "angular" else sensor_map.values
    return calibration.apply(values, image_hw, **region)
