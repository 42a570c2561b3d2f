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

Two more forms (``homography.py``, ``angular.py``), told apart by their key (``loading.FORMS``):

    homography: [[h00, h01, h02], [h10, h11, h12], [h20, h21, h22]]   # sensor (col, row) -> RGB (u, v)
    sensor_hw: [rows, cols]          # sizes the homography was fitted for (rescaled for other sizes)
    image_hw: [H, W]
    interpolation: linear            # optional

    projection:                      # angular maps only: each RGB pixel's ray -> the sensor's (az, el)
      camera_matrix: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]   # RGB intrinsics (OpenCV: x right, y down)
      image_hw: [H, W]               # size the intrinsics are for (rescaled for other sizes)
      rotation: [[...], [...], [...]]  # R, camera -> sensor frame: X_sensor = R X_camera + t (orthonormal;
                                     # det -1 when it flips y: the sensor frame is left-handed)
      translation: [tx, ty, tz]      # t, metres
      plane: [nx, ny, nz, d]         # working plane (the table) in camera coordinates: n . X = d

``python -m omnivla.calibrate`` fits a homography from point pairs and writes the first form. The
homography and rotate/crop forms act on the displayed sensor image (angular maps flipped elevation-up).
"""

from omnivla.sensors.calibration.angular import AngularProjection
from omnivla.sensors.calibration.common import (
    INTERPOLATION,
    MIN_SUPPORT,
    Box,
    Calibration,
    CalibrationError,
    CalibrationFileNotFoundError,
    box_is_full,
    check_box,
    check_interpolation,
    normalised_warp,
)
from omnivla.sensors.calibration.homography import Homography, fit_homography
from omnivla.sensors.calibration.loading import FORMS, apply_calibration, load_calibration
from omnivla.sensors.calibration.rotate_crop import FIELDS, RotateCropResize

__all__ = [
    "FIELDS",
    "FORMS",
    "INTERPOLATION",
    "MIN_SUPPORT",
    "AngularProjection",
    "Box",
    "Calibration",
    "CalibrationError",
    "CalibrationFileNotFoundError",
    "Homography",
    "RotateCropResize",
    "apply_calibration",
    "box_is_full",
    "check_box",
    "check_interpolation",
    "fit_homography",
    "load_calibration",
    "normalised_warp",
]
