import numpy as np
import pytest

from omnivla.perception.representation import blend, compose


@pytest.fixture
def images():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (16, 20, 3), dtype=np.uint8)
    sensor = rng.integers(0, 256, (16, 20, 3), dtype=np.uint8)
    mask = rng.random((16, 20)) > 0.5
    return rgb, sensor, mask


@pytest.mark.parametrize("alpha", [1.0, 0.0, 0.3, 0.75])
def test_eq3_inside_and_outside_the_mask(images, alpha):
    rgb, sensor, mask = images
    out = compose("masked", rgb, {"thermal": sensor}, {"thermal": mask}, alpha=alpha)["thermal"]
    expected_inside = np.rint(alpha * sensor.astype(np.float64) + (1 - alpha) * rgb.astype(np.float64))
    np.testing.assert_array_equal(out[mask], expected_inside[mask].astype(np.uint8))
    np.testing.assert_array_equal(out[~mask], rgb[~mask])


def test_alpha_one_copies_sensor_pixels_exactly(images):
    rgb, sensor, mask = images
    out = blend(rgb, sensor, mask, 1.0)
    np.testing.assert_array_equal(out[mask], sensor[mask])


def test_alpha_per_sensor(images):
    rgb, sensor, mask = images
    out = compose(
        "masked", rgb, {"a": sensor, "b": sensor}, {"a": mask, "b": mask}, alpha={"a": 1.0, "b": 0.0}
    )
    np.testing.assert_array_equal(out["a"][mask], sensor[mask])
    np.testing.assert_array_equal(out["b"], rgb)


def test_rgb_mode_has_no_sensor_images_and_raw_is_the_sensor_image(images):
    rgb, sensor, mask = images
    assert compose("rgb", rgb, {"thermal": sensor}, {"thermal": mask}) == {}
    raw = compose("raw", rgb, {"thermal": sensor}, {})
    np.testing.assert_array_equal(raw["thermal"], sensor)


def test_bad_masks_and_images_are_named(images):
    rgb, sensor, mask = images
    with pytest.raises(ValueError, match="mask 'thermal'"):
        compose("masked", rgb, {"thermal": sensor}, {"thermal": mask[:8]})
    with pytest.raises(ValueError, match="mask 'thermal'"):
        compose("masked", rgb, {"thermal": sensor}, {"thermal": mask.astype(np.uint8)})
    with pytest.raises(ValueError, match="sensor image 'thermal'"):
        compose("raw", rgb, {"thermal": sensor[:, :10]}, {})
    with pytest.raises(KeyError, match="no mask for sensor 'thermal'"):
        compose("masked", rgb, {"thermal": sensor}, {})
    with pytest.raises(ValueError, match="unknown representation"):
        compose("overlay", rgb, {}, {})
    with pytest.raises(ValueError, match="alpha"):
        blend(rgb, sensor, mask, 1.5)
