"""A calibration given as a file is keyed by its numbers: editing the file changes the fingerprint."""

from omnivla.perception.pipeline import SensorPipeline

REPRESENTATION = {"mode": "masked", "alpha": 1.0}
SEGMENTER = {"plugin": "full"}
PROMPTER = {"plugin": "static"}


def pipeline_with(calibration):
    sensor = {"thermal": {"plugin": "thermal", "calibration": calibration}}
    return SensorPipeline.from_config(sensor, REPRESENTATION, SEGMENTER, PROMPTER, "observation.images.top")


def test_editing_a_calibration_file_changes_the_fingerprint(tmp_path):
    path = tmp_path / "thermal_calibration.yaml"
    path.write_text("rotation_deg: 0.0\ncrop: [0.0, 0.0, 1.0, 1.0]\n")
    before = pipeline_with(str(path))
    path.write_text("rotation_deg: 25.0\ncrop: [0.0, 0.0, 1.0, 1.0]\n")
    after = pipeline_with(str(path))
    assert before.fingerprint() != after.fingerprint()
    assert after.spec["sensor"]["thermal"]["calibration"]["rotation_deg"] == 25.0
    inline = pipeline_with({"rotation_deg": 25.0, "crop": [0.0, 0.0, 1.0, 1.0]})
    assert inline.fingerprint() == after.fingerprint()  # the same numbers, however they were given
