"""Fit a sensor-to-RGB homography from point pairs and write the calibration YAML.

    python -m omnivla.calibrate POINTS.yaml -o CALIBRATION.yaml [--sensor thermal]

POINTS.yaml::

    sensor_hw: [24, 32]      # size of the (displayed) sensor image the points were read from
    image_hw: [480, 640]     # RGB image size
    pairs:                   # >= 4 pairs: [sensor col, sensor row, rgb u, rgb v] in pixels
      - [3.5, 2.0, 40.0, 22.5]
      ...

With ``--sensor NAME`` the calibration is written under that key (the one-file-per-rig form); the RMS and
maximum reprojection error (RGB pixels) are printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from omnivla.sensors.calibration import CalibrationError
from omnivla.sensors.projection import Homography, fit_homography


def fit_file(points_path: Path) -> tuple[Homography, np.ndarray]:
    data = yaml.safe_load(Path(points_path).read_text())
    where = f"points file '{points_path}'"
    if not isinstance(data, dict) or "pairs" not in data:
        raise CalibrationError(f"{where}: expected a mapping with 'sensor_hw', 'image_hw' and 'pairs'")
    pairs = np.asarray(data["pairs"], dtype=np.float64)
    if pairs.ndim != 2 or pairs.shape[1] != 4:
        raise CalibrationError(
            f"{where}: field 'pairs' must be rows [col, row, u, v], got shape {pairs.shape}"
        )
    m, err = fit_homography(pairs[:, :2], pairs[:, 2:])
    hom = Homography.from_dict(
        {"homography": m.tolist(), "sensor_hw": data.get("sensor_hw"), "image_hw": data.get("image_hw")},
        where,
    )
    return hom, err


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m omnivla.calibrate", description=__doc__.split("\n")[0])
    parser.add_argument("points", type=Path, help="YAML of point pairs")
    parser.add_argument("-o", "--output", type=Path, required=True, help="calibration YAML to write")
    parser.add_argument("--sensor", default=None, help="write under this sensor name")
    args = parser.parse_args(argv)
    try:
        hom, err = fit_file(args.points)
    except (CalibrationError, OSError, yaml.YAMLError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = hom.to_dict() if args.sensor is None else {args.sensor: hom.to_dict()}
    args.output.write_text(yaml.safe_dump(out, sort_keys=False))
    rms = float(np.sqrt(np.mean(err**2)))
    print(f"homography from {len(err)} pairs: reprojection error rms {rms:.3f} px, max {err.max():.3f} px")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
