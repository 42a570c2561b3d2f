"""Homography and angular projection, importable here too (they live in omnivla.sensors.calibration)."""

from omnivla.sensors.calibration.angular import AngularProjection
from omnivla.sensors.calibration.homography import Homography, fit_homography

__all__ = ["AngularProjection", "Homography", "fit_homography"]
