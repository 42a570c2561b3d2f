"""The whole Grounded SAM 2 path on CPU with tiny random models written offline."""

from __future__ import annotations

import pickle
import time

import numpy as np
import pytest

from omnivla.perception.fallback import EmptyMaskError
from omnivla.perception.tiny_models import write_tiny_grounded_sam2
from omnivla.registry import SEGMENTERS
from omnivla_plugins.segmenters.grounded_sam2 import ModelUnavailableError, _track

PHRASES = ["drink can", "box"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny_grounded_sam2(tmp_path_factory.mktemp("gsam2"))


_LOADED: dict = {}


def build(tiny, **kw):
    """A segmenter on the tiny models; the loaded models are shared between tests (loading takes ~1 s)."""
    det, sam = tiny
    params = {"box_threshold": 0.0, "text_threshold": 0.0} | kw
    seg = SEGMENTERS.build("grounded_sam2", detector=str(det), sam=str(sam), **params)
    if tiny not in _LOADED:
        _LOADED[tiny] = seg._load()
    seg._models = _LOADED[tiny]
    return seg


def frames(n=3, hw=(48, 64), seed=0):
    return list(np.random.default_rng(seed).integers(0, 256, (n, *hw, 3), dtype=np.uint8))


def test_batched_masks_on_cpu_match_single_frames(tiny):
    seg = build(tiny, max_objects=3)
    rgbs = frames(2)
    batch = seg.segment_batch(rgbs, [PHRASES] * 2)
    assert all(m.dtype == bool and m.shape == (48, 64) for m in batch)
    assert any(m.any() for m in batch)
    single = [seg.segment(r, PHRASES) for r in rgbs]
    assert all(np.array_equal(a, b) for a, b in zip(batch, single, strict=True))
    dets = seg.detect(rgbs, [PHRASES] * 2)
    assert all(0 < len(d) <= 3 for d in dets)
    assert all(p in PHRASES and x1 > x0 and y1 > y0 for d in dets for p, _, (x0, y0, x1, y1) in d)
    per = seg.segment_phrases(rgbs[0], PHRASES)
    assert set(per) == set(PHRASES)
    assert np.array_equal(per["drink can"] | per["box"], batch[0])


def test_dilation_grows_and_thresholds_find_nothing(tiny):
    rgb = frames(1)[0]
    plain = build(tiny, max_objects=1).segment(rgb, PHRASES)
    grown = build(tiny, max_objects=1, dilate_px=2).segment(rgb, PHRASES)
    assert plain.any() and not plain.all()
    assert grown.sum() > plain.sum() and not (plain & ~grown).any()
    nothing = build(tiny, box_threshold=1.01)
    assert not nothing.segment(rgb, PHRASES).any()


def test_finding_nothing_goes_through_the_empty_mask_policy(tiny):
    from omnivla.perception.pipeline import SensorPipeline
    from omnivla.registry import PROMPTERS, SENSORS

    pipe = SensorPipeline(
        {"thermal": SENSORS.build("thermal")},
        "masked",
        build(tiny, box_threshold=1.01),
        PROMPTERS.build("static"),
        1.0,
        "rgb",
        empty_mask="raise",
    )
    rgb = frames(1)[0]
    with pytest.raises(EmptyMaskError, match="thermal"):
        pipe.images(rgb, {"thermal": np.full((24, 32), 30.0, np.float32)}, "task")


def test_detection_period_tracks_between_detections(tiny, monkeypatch):
    seg = build(tiny, detection_period=3)
    calls = []
    real = seg.detect
    monkeypatch.setattr(seg, "detect", lambda r, p: calls.append(len(r)) or real(r, p))
    rgbs = frames(5)
    masks = seg.segment_batch(rgbs, [PHRASES] * 5)
    assert len(masks) == 5 and calls == [1, 1]  # frames 0 and 3; 1, 2 and 4 are tracked
    seg.reset()
    seg.segment_batch(rgbs[:2], [PHRASES] * 2)
    assert calls[2:] == [1]  # reset: the next frame is a detection frame
    seg.segment_batch(rgbs[:1], [["box"]])
    assert calls[3:] == [1]  # new phrases: detect at once


def test_flow_tracker_follows_a_moving_object():
    rng = np.random.default_rng(1)
    texture = (rng.random((20, 20)) * 255).astype(np.uint8)
    prev = np.zeros((64, 64), np.uint8)
    prev[10:30, 10:30] = texture
    cur = np.zeros((64, 64), np.uint8)
    cur[14:34, 16:36] = texture  # moved by (dy=4, dx=6)
    mask = np.zeros((64, 64), bool)
    mask[10:30, 10:30] = True
    moved = _track(prev, cur, mask)
    ys, xs = np.nonzero(moved)
    assert abs(ys.min() - 14) <= 1 and abs(xs.min() - 16) <= 1


def test_offline_hub_id_fails_at_once_naming_the_model(monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    seg = SEGMENTERS.build("grounded_sam2", detector="nobody/grounding-dino-missing")
    t0 = time.perf_counter()
    with pytest.raises(ModelUnavailableError, match=r"nobody/grounding-dino-missing.*segmenter.detector=DIR"):
        seg.preflight()
    assert time.perf_counter() - t0 < 5
    with pytest.raises(ModelUnavailableError, match="HF_HUB_OFFLINE"):
        seg.segment(frames(1)[0], PHRASES)


def test_local_folder_without_config_and_bad_options(tmp_path):
    with pytest.raises(ModelUnavailableError, match="has no config.json"):
        SEGMENTERS.build("grounded_sam2", detector=str(tmp_path)).preflight()
    with pytest.raises(ValueError, match="detection_period"):
        SEGMENTERS.build("grounded_sam2", detection_period=0)
    with pytest.raises(ValueError, match="dtype"):
        SEGMENTERS.build("grounded_sam2", dtype="int8")


def test_pickles_without_models_and_fingerprint_ignores_speed_settings(tiny):
    seg = build(tiny)
    seg.segment(frames(1)[0], PHRASES)
    clone = pickle.loads(pickle.dumps(seg))
    assert clone._models is None
    assert build(tiny, batch_size=2, device="cpu").fingerprint() == seg.fingerprint()
    assert build(tiny, box_threshold=0.5).fingerprint() != seg.fingerprint()


def test_text_threshold_requires_the_whole_phrase():
    import torch

    from omnivla_plugins.segmenters.grounded_sam2 import phrase_scores

    # 2 query boxes x 4 tokens: phrase 0 = tokens 0-1 ("drink can"), phrase 1 = token 3 ("bowl")
    probs = torch.tensor([[0.9, 0.1, 0.0, 0.2], [0.6, 0.5, 0.0, 0.7]])
    spans = [[0, 1], [3]]
    score, which, keep = phrase_scores(probs, spans, box_threshold=0.35, text_threshold=0.25)
    assert keep.tolist() == [False, True]  # box 0 recognised only "drink"; box 1 both words, and "bowl"
    assert which[1].item() == 1 and score[1].item() == pytest.approx(0.7)
    _, which, keep = phrase_scores(probs, spans, box_threshold=0.35, text_threshold=0.05)
    assert keep.tolist() == [True, True] and which[0].item() == 0


def test_phrase_spans_keep_phrase_indices_when_one_has_no_tokens(tiny):
    """A phrase without tokens (empty) is skipped without shifting the later phrases' indices."""
    from transformers import AutoProcessor

    from omnivla_plugins.segmenters.grounded_sam2 import _phrase_token_spans

    tokenizer = AutoProcessor.from_pretrained(tiny[0]).tokenizer
    phrases = ["drink can", "", "bowl"]
    text = ". ".join(phrases) + "."
    found = _phrase_token_spans(tokenizer, text, phrases, 256)
    assert [k for k, _ in found] == [0, 2]
    offsets = tokenizer(text, return_offsets_mapping=True)["offset_mapping"]
    assert "".join(text[offsets[t][0] : offsets[t][1]] for t in found[1][1]) == "bowl"
