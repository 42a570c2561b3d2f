"""Model-free segmenters, mask post-processing, the empty-mask policy and the pipeline's contract checks."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from omnivla.perception import masks as mask_ops
from omnivla.perception.fallback import EmptyMaskError
from omnivla.perception.pipeline import SensorPipeline
from omnivla.perception.representation import blend, compose
from omnivla.perception.segmenter import ALIGNED_KEY, SENSOR_NAME_KEY, Segmenter
from omnivla.registry import PROMPTERS, SEGMENTERS, SENSORS

HW = (48, 64)


class Fixed(Segmenter):
    """Returns whatever mask it was given (tests the pipeline's handling of a segmenter's output)."""

    registry_name = "fixed"

    def __init__(self, mask):
        self.mask = mask
        self.calls = 0

    def segment(self, rgb, phrases, observation=None):
        self.calls += 1
        return self.mask


def thermal_pipeline(segmenter, empty_mask="rgb", alpha=1.0, mode="masked") -> SensorPipeline:
    return SensorPipeline(
        sensors={"thermal": SENSORS.build("thermal")},
        mode=mode,
        segmenter=segmenter,
        prompter=PROMPTERS.build("static", phrases={"thermal": ["drink can"]}),
        alpha=alpha,
        rgb_key="observation.images.top",
        empty_mask=empty_mask,
    )


def hot_frame(sensor) -> np.ndarray:
    rows, cols = sensor.raw_spec().shape
    raw = np.full((rows, cols), 20.0, np.float32)
    raw[rows // 3 : rows // 2, cols // 3 : cols // 2] = 40.0
    return raw


def test_boxes_segmenter_fractions_pixels_and_per_sensor():
    rgb = np.zeros((*HW, 3), np.uint8)
    seg = SEGMENTERS.build("boxes", boxes=[[0.0, 0.0, 0.5, 0.5]])
    m = seg.segment(rgb, [])
    assert m.dtype == bool and m[:24, :32].all() and not m[24:, :].any() and not m[:, 32:].any()
    px = SEGMENTERS.build("boxes", boxes=[[10, 5, 20, 15]], fractions=False).segment(rgb, [])
    assert px.sum() == 10 * 10 and px[5, 10] and not px[15, 20]
    per = SEGMENTERS.build("boxes", boxes={"thermal": [[0, 0, 1, 1]]})
    assert per.segment(rgb, [], {SENSOR_NAME_KEY: "thermal"}).all()
    with pytest.raises(KeyError, match="no boxes for sensor 'mmwave'"):
        per.segment(rgb, [], {SENSOR_NAME_KEY: "mmwave"})


@pytest.mark.parametrize("boxes", [[[0.5, 0.1, 0.2, 0.9]], [[0.1, 0.2, 0.3]]])
def test_boxes_segmenter_rejects_bad_boxes(boxes):
    with pytest.raises(ValueError, match=r"segmenter.boxes .*box 0"):
        SEGMENTERS.build("boxes", boxes=boxes)


def test_sensor_threshold_segmenter_masks_the_hot_region_through_the_pipeline():
    pipe = thermal_pipeline(SEGMENTERS.build("sensor", thresholds={"thermal": 30.0}))
    sensor = pipe.sensors["thermal"]
    rgb = np.full((*HW, 3), 90, np.uint8)
    r = pipe.render(rgb, {"thermal": hot_frame(sensor)}, "task")
    aligned = r.aligned["thermal"]
    expected = np.nan_to_num(aligned, nan=-np.inf) >= 30.0
    assert expected.any() and (r.masks["thermal"] == expected).all()
    # eq. 3: sensor colours inside the mask, RGB outside
    assert (r.masked["thermal"][~expected] == 90).all()
    assert (r.masked["thermal"][expected] == r.raw["thermal"][expected]).all()


def test_sensor_threshold_segmenter_errors_name_the_missing_piece():
    seg = SEGMENTERS.build("sensor", thresholds={"thermal": 30.0})
    rgb = np.zeros((*HW, 3), np.uint8)
    with pytest.raises(KeyError, match=ALIGNED_KEY):
        seg.segment(rgb, [], {SENSOR_NAME_KEY: "thermal"})
    with pytest.raises(KeyError, match="no threshold for sensor 'mmwave'"):
        seg.segment(rgb, [], {SENSOR_NAME_KEY: "mmwave", ALIGNED_KEY: np.zeros(HW, np.float32)})


def test_small_region_removal_and_dilation():
    m = np.zeros((20, 20), bool)
    m[2:8, 2:8] = True  # 36 px
    m[15, 15] = True  # speckle
    kept = mask_ops.remove_small_regions(m, 4)
    assert kept[2:8, 2:8].all() and not kept[15, 15]
    grown = mask_ops.dilate(kept, 1)
    assert grown[1, 4] and grown[8, 4] and grown.sum() > kept.sum() and not grown[15, 15]


@pytest.mark.parametrize(("policy", "expect"), [("rgb", "rgb"), ("raw", "sensor")])
def test_empty_mask_fallbacks_are_applied_counted_and_logged(policy, expect, caplog):
    pipe = thermal_pipeline(Fixed(np.zeros(HW, bool)), empty_mask=policy)
    rgb = np.full((*HW, 3), 7, np.uint8)
    raw = {"thermal": hot_frame(pipe.sensors["thermal"])}
    with caplog.at_level(logging.WARNING):
        r = pipe.render(rgb, raw, "task")
        pipe.render(rgb, raw, "task")
    assert pipe.fallback.counts["thermal"] == 2
    assert "segmenter found nothing for sensor 'thermal'" in caplog.text
    if expect == "rgb":
        assert (r.masked["thermal"] == rgb).all()
    else:
        assert (r.masked["thermal"] == r.raw["thermal"]).all()


def test_empty_mask_raise_and_bad_policy():
    pipe = thermal_pipeline(Fixed(np.zeros(HW, bool)), empty_mask="raise")
    with pytest.raises(EmptyMaskError, match="thermal"):
        pipe.images(np.zeros((*HW, 3), np.uint8), {"thermal": hot_frame(pipe.sensors["thermal"])}, "t")
    with pytest.raises(ValueError, match="representation.empty_mask"):
        thermal_pipeline(Fixed(None), empty_mask="skip")


@pytest.mark.parametrize(
    ("mask", "match"), [(np.ones(HW, np.uint8), "uint8"), (np.ones((10, 10), bool), r"\(10, 10\)")]
)
def test_pipeline_rejects_a_segmenter_mask_of_wrong_type_or_size(mask, match):
    pipe = thermal_pipeline(Fixed(mask))
    with pytest.raises(ValueError, match=f"segmenter 'fixed' returned .*{match}"):
        pipe.images(np.zeros((*HW, 3), np.uint8), {"thermal": hot_frame(pipe.sensors["thermal"])}, "t")


def test_compose_rejects_size_and_dtype_mismatches():
    rgb = np.zeros((*HW, 3), np.uint8)
    img = np.zeros((*HW, 3), np.uint8)
    with pytest.raises(ValueError, match="mask 'thermal' must be bool"):
        compose("masked", rgb, {"thermal": img}, {"thermal": np.ones(HW, np.uint8)})
    with pytest.raises(ValueError, match="mask 'thermal' must be bool"):
        compose("masked", rgb, {"thermal": img}, {"thermal": np.ones((HW[0] + 1, HW[1]), bool)})
    with pytest.raises(ValueError, match="sensor image 'thermal'"):
        compose("masked", rgb, {"thermal": np.zeros((10, 10, 3), np.uint8)}, {"thermal": np.ones(HW, bool)})


def test_fast_blend_equals_eq3_reference():
    rng = np.random.default_rng(0)
    rgb, sensor = (rng.integers(0, 256, (*HW, 3), dtype=np.uint8) for _ in range(2))
    mask = rng.random(HW) > 0.5
    for alpha in (1.0, 0.3):
        ref = mask[..., None] * (alpha * sensor.astype(float) + (1 - alpha) * rgb) + (~mask[..., None]) * rgb
        assert np.array_equal(blend(rgb, sensor, mask, alpha), np.clip(np.rint(ref), 0, 255).astype(np.uint8))
    # non-contiguous inputs (views) give the same result
    assert np.array_equal(
        blend(rgb[:, ::-1], sensor[:, ::-1], mask[:, ::-1], 1.0), blend(rgb, sensor, mask, 1.0)[:, ::-1]
    )


def test_fingerprint_tracks_every_pixel_setting():
    seg = {"plugin": "full"}
    base = dict(sensor_cfg={"thermal": {"plugin": "thermal"}}, segmenter_cfg=seg, rgb_key="k")

    def fp(rep=None, prompter=None, **sensor):
        cfg = dict(base)
        if sensor:
            cfg["sensor_cfg"] = {"thermal": {"plugin": "thermal", **sensor}}
        return SensorPipeline.from_config(
            representation_cfg=rep or {"mode": "masked"}, prompter_cfg=prompter or {"plugin": "static"}, **cfg
        ).fingerprint()

    ref = fp()
    assert fp() == ref
    assert fp(rep={"mode": "masked", "alpha": 0.5}) != ref
    assert fp(vmax=50.0) != ref
    assert fp(calibration={"rotation_deg": 3.0, "crop": [0, 0, 1, 1]}) != ref
    assert fp(prompter={"plugin": "static", "phrases": {"thermal": ["mug"]}}) != ref
    assert fp(rep={"mode": "masked", "empty_mask": "raw"}) != ref


def test_a_pipeline_is_immutable_and_assembles_the_steps_of_its_representation():
    import dataclasses

    from omnivla.perception import steps

    def pipe(mode, **kwargs):
        return SensorPipeline.from_config(
            {"thermal": {"plugin": "thermal"}},
            {"mode": mode},
            {"plugin": "full"},
            {"plugin": "static"},
            "rgb",
            **kwargs,
        )

    masked = pipe("masked")
    with pytest.raises(dataclasses.FrozenInstanceError):
        masked.mode = "raw"
    kinds = {mode: [type(s) for s in pipe(mode).image_steps] for mode in ("rgb", "raw", "masked")}
    assert kinds == {
        "rgb": [],
        "raw": [steps.Calibrate, steps.ComposeRaw, steps.BlankMissing],
        "masked": [steps.Calibrate, steps.Segment, steps.ComposeMasked, steps.BlankMissing],
    }
    segment = masked.image_steps[1]
    assert segment.segmenter is masked.segmenter and segment.fallback is masked.fallback
    # what a robot needs beyond the config is assembled in, never swapped in later
    live = pipe("masked", prompt_refresh_s=5.0, segment_every=3)
    assert live.prompter.registry_name == "refreshing" and live.segmenter.registry_name == "periodic"
    assert live.image_steps[1].prompter is live.prompter and live.image_steps[1].segmenter is live.segmenter
    live.prompter.close()
