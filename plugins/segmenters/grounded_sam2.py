"""``grounded_sam2``: Grounding DINO turns phrases into boxes, SAM 2 turns boxes into masks (paper III-B).

Both models come through HF transformers from a hub id or a local folder. Detection can run every
``detection_period`` frames; in between, each object's mask follows the object with a cheap sparse optical
flow tracker (median Lucas-Kanade motion of corners inside the mask), so segmentation runs at a lower rate
than control. Models load on first use; whether they can be loaded is checked before, so an
unreachable hub fails at once (:meth:`preflight`, which precompute and the data module call before any
frame), naming the model and how to point at a local copy.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np

from omnivla.perception import masks as mask_ops
from omnivla.perception.segmenter import SENSOR_NAME_KEY, Segmenter
from omnivla.registry import SEGMENTERS

log = logging.getLogger(__name__)

DETECTORS = {"tiny": "IDEA-Research/grounding-dino-tiny", "base": "IDEA-Research/grounding-dino-base"}
SAMS = {
    "tiny": "facebook/sam2.1-hiera-tiny",
    "small": "facebook/sam2.1-hiera-small",
    "base-plus": "facebook/sam2.1-hiera-base-plus",
    "large": "facebook/sam2.1-hiera-large",
}


class ModelUnavailableError(RuntimeError):
    """A segmentation model that is neither a local folder nor loadable from the hub."""


def resolve_model(name_or_path: str, what: str, option: str) -> str:
    """Local folder, or a hub id that is cached or reachable; otherwise fail now with instructions."""
    if os.path.isdir(name_or_path):
        if not os.path.isfile(os.path.join(name_or_path, "config.json")):
            raise ModelUnavailableError(f"{what} folder '{name_or_path}' ({option}) has no config.json")
        return name_or_path
    from huggingface_hub import hf_hub_download, snapshot_download

    try:
        return snapshot_download(name_or_path, local_files_only=True)
    except Exception:
        pass
    offline = os.environ.get("HF_HUB_OFFLINE", "0") not in ("0", "", "false", "False")
    try:
        if offline:
            raise OSError("HF_HUB_OFFLINE=1")
        hf_hub_download(name_or_path, "config.json", etag_timeout=5)
    except Exception as exc:
        raise ModelUnavailableError(
            f"cannot load the {what} '{name_or_path}': it is not a local folder, not in the hub cache, and "
            f"the model hub {'is disabled (HF_HUB_OFFLINE=1)' if offline else 'could not be reached'} "
            f"({type(exc).__name__}). Download it where the hub is reachable "
            f"(`hf download {name_or_path} --local-dir DIR`) and set {option}=DIR."
        ) from exc
    return name_or_path


@SEGMENTERS.register("grounded_sam2")
class GroundedSAM2Segmenter(Segmenter):
    """Phrases -> boxes (Grounding DINO) -> masks (SAM 2); union of up to ``max_objects`` objects."""

    reads = frozenset()  # the RGB frame and the phrases only

    def __init__(
        self,
        detector: str = "tiny",
        sam: str = "tiny",
        box_threshold: float = 0.35,
        text_threshold: float = 0.25,
        nms_iou: float = 0.5,
        max_objects: int = 5,
        min_region_px: int = 0,
        dilate_px: int = 0,
        detection_period: int = 1,
        tracker: str = "flow",
        batch_size: int = 8,
        device: str = "auto",
        dtype: str = "auto",
    ) -> None:
        if detection_period < 1:
            raise ValueError(f"segmenter.detection_period must be >= 1, got {detection_period}")
        if dtype not in ("auto", "float32", "float16", "bfloat16"):
            raise ValueError(f"segmenter.dtype must be auto, float32, float16 or bfloat16, got '{dtype}'")
        if tracker not in ("flow", "hold"):
            raise ValueError(f"segmenter.tracker must be 'flow' or 'hold', got '{tracker}'")
        self.detector = DETECTORS.get(detector, detector)
        self.sam = SAMS.get(sam, sam)
        self.box_threshold = float(box_threshold)
        self.text_threshold = float(text_threshold)
        self.nms_iou = float(nms_iou)
        self.max_objects = int(max_objects)
        self.min_region_px = int(min_region_px)
        self.dilate_px = int(dilate_px)
        self.detection_period = int(detection_period)
        self.tracker = tracker
        self.batch_size = int(batch_size)
        self.device = device
        self.dtype = dtype
        self._paths: tuple[str, str] | None = None
        self._models: tuple | None = None
        self._state: dict[str, Any] = {}

    def fingerprint(self) -> dict[str, Any]:
        skip = {"batch_size", "device"}  # speed only, never the pixels
        return {k: v for k, v in super().fingerprint().items() if k not in skip}

    def __getstate__(self) -> dict:  # data-loader workers load their own copy of the models
        return {**self.__dict__, "_models": None}

    def reset(self) -> None:
        self._state = {}

    def preflight(self) -> tuple[str, str]:
        """Where both models load from; raises :class:`ModelUnavailableError` at once when they cannot."""
        if self._paths is None:
            self._paths = (
                resolve_model(self.detector, "Grounding DINO detector", "segmenter.detector"),
                resolve_model(self.sam, "SAM 2 model", "segmenter.sam"),
            )
        return self._paths

    # ---- models -------------------------------------------------------------------------------------
    def _load(self):
        if self._models is None:
            import torch
            from transformers import AutoProcessor, GroundingDinoForObjectDetection, Sam2Model, Sam2Processor

            device = (
                self.device if self.device != "auto" else ("cuda" if torch.cuda.is_available() else "cpu")
            )
            if self.dtype == "auto":
                dtype = torch.bfloat16 if device.startswith("cuda") else torch.float32
            else:
                dtype = getattr(torch, self.dtype)  # one of float32, float16, bfloat16 (checked in __init__)
            det_path, sam_path = self.preflight()
            dino = GroundingDinoForObjectDetection.from_pretrained(det_path).to(device, dtype).eval()
            sam = Sam2Model.from_pretrained(sam_path).to(device, dtype).eval()
            self._models = (
                dino,
                AutoProcessor.from_pretrained(det_path),
                sam,
                Sam2Processor.from_pretrained(sam_path),
                device,
                dtype,
            )
        return self._models

    def detect(self, rgbs: Sequence[np.ndarray], phrases: Sequence[list[str]]) -> list[list[tuple]]:
        """Per frame: up to ``max_objects`` (phrase, score, [x0, y0, x1, y1] pixels), best first."""
        import torch
        from torchvision.ops import nms

        dino, processor, _, _, device, dtype = self._load()
        texts = [". ".join(p.strip().lower() for p in ps) + "." for ps in phrases]
        inputs = processor(images=list(rgbs), text=texts, return_tensors="pt", padding="longest")
        inputs = {k: v.to(device) for k, v in inputs.items()}
        inputs["pixel_values"] = inputs["pixel_values"].to(dtype)
        with torch.inference_mode():
            out = dino(**inputs)
        probs = out.logits.float().sigmoid().cpu()  # (B, Q, max_text_len)
        boxes = out.pred_boxes.float().cpu()  # (B, Q, 4) cx, cy, w, h in [0, 1]
        result = []
        for b, (rgb, ps, text) in enumerate(zip(rgbs, phrases, texts, strict=True)):
            found = _phrase_token_spans(processor.tokenizer, text, ps, probs.shape[-1])
            if not found:
                result.append([])
                continue
            phrase_of, spans = zip(*found, strict=True)
            score, which, keep = phrase_scores(probs[b], spans, self.box_threshold, self.text_threshold)
            h, w = rgb.shape[:2]
            cx, cy, bw, bh = boxes[b].unbind(-1)
            xyxy = torch.stack(
                [(cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h], -1
            )
            xyxy = xyxy.clamp(min=0).minimum(torch.tensor([w, h, w, h], dtype=xyxy.dtype))
            keep &= (xyxy[:, 2] > xyxy[:, 0]) & (xyxy[:, 3] > xyxy[:, 1])
            idx = keep.nonzero().flatten()
            idx = idx[nms(xyxy[idx], score[idx], self.nms_iou)][: self.max_objects]
            result.append([(ps[phrase_of[int(which[i])]], float(score[i]), xyxy[i].tolist()) for i in idx])
        return result

    def masks_from_boxes(self, rgbs: Sequence[np.ndarray], detections: Sequence[list[tuple]]) -> list[list]:
        """Per frame: one bool (H, W) mask per detection, from SAM 2 prompted with its box."""
        import torch

        _, _, sam, processor, device, dtype = self._load()
        out: list[list] = [[] for _ in rgbs]
        todo = [i for i, d in enumerate(detections) if d]
        if not todo:
            return out
        n = max(len(detections[i]) for i in todo)  # pad with the last box: one rectangular batch
        boxes = [
            [d[2] for d in detections[i]] + [detections[i][-1][2]] * (n - len(detections[i])) for i in todo
        ]
        inputs = processor(images=[rgbs[i] for i in todo], input_boxes=boxes, return_tensors="pt")
        original_sizes = inputs["original_sizes"]
        inputs = {k: v.to(device) for k, v in inputs.items() if k != "original_sizes"}
        inputs["pixel_values"] = inputs["pixel_values"].to(dtype)
        with torch.inference_mode():
            pred = sam(**inputs, multimask_output=False).pred_masks.float().cpu()
        masks = processor.post_process_masks(pred, original_sizes)
        for j, i in enumerate(todo):
            m = masks[j][:, 0].numpy().astype(bool)
            out[i] = [m[k] for k in range(len(detections[i]))]
        return out

    # ---- segmenter contract -------------------------------------------------------------------------
    def segment_objects(
        self, rgbs: Sequence[np.ndarray], phrases: Sequence[list[str]], stream: str = "default"
    ) -> list[list[tuple[str, np.ndarray]]]:
        """Per frame: (phrase, mask) per object. Frames of one stream come in order; between detections
        (every ``detection_period`` frames) the masks are tracked, not re-detected."""
        state = self._state.setdefault(stream, {"n": 0, "objects": [], "gray": None, "phrases": None})
        result: list = [None] * len(rgbs)
        detect_idx = []
        for i, ps in enumerate(phrases):
            if state["n"] % self.detection_period == 0 or state["phrases"] != list(ps):
                detect_idx.append(i)
            state["n"] += 1
            state["phrases"] = list(ps)
        if self.detection_period == 1:  # every frame detected: batch them
            for start in range(0, len(rgbs), self.batch_size):
                chunk = list(range(start, min(start + self.batch_size, len(rgbs))))
                for i, objs in zip(
                    chunk,
                    self._detect_and_segment([rgbs[i] for i in chunk], [phrases[i] for i in chunk]),
                    strict=True,
                ):
                    result[i] = objs
            state["gray"] = _gray(rgbs[-1])
            state["objects"] = result[-1]
            return result
        for i, rgb in enumerate(rgbs):  # sequential: tracking needs the previous frame
            gray = _gray(rgb)
            if i in detect_idx or state["gray"] is None:
                objs = self._detect_and_segment([rgb], [phrases[i]])[0]
            elif self.tracker == "flow":
                objs = [(p, _track(state["gray"], gray, m)) for p, m in state["objects"]]
            else:
                objs = list(state["objects"])
            state["gray"], state["objects"] = gray, objs
            result[i] = objs
        return result

    def _detect_and_segment(self, rgbs, phrases) -> list[list[tuple[str, np.ndarray]]]:
        detections = self.detect(rgbs, phrases)
        masks = self.masks_from_boxes(rgbs, detections)
        return [
            [
                (d[0], mask_ops.remove_small_regions(m, self.min_region_px))
                for d, m in zip(ds, ms, strict=True)
            ]
            for ds, ms in zip(detections, masks, strict=True)
        ]

    def _union(self, rgb: np.ndarray, objects: list[tuple[str, np.ndarray]]) -> np.ndarray:
        mask = np.zeros(rgb.shape[:2], dtype=bool)
        for _, m in objects:
            mask |= m
        return mask_ops.dilate(mask, self.dilate_px)

    def segment_phrases(self, rgb: np.ndarray, phrases: list[str]) -> dict[str, np.ndarray]:
        """Per-phrase masks of one frame (no tracking): phrase -> union of its objects."""
        objects = self._detect_and_segment([rgb], [phrases])[0]
        out = {p: np.zeros(rgb.shape[:2], dtype=bool) for p in phrases}
        for p, m in objects:
            out[p] |= m
        return {p: mask_ops.dilate(m, self.dilate_px) for p, m in out.items()}

    def segment(self, rgb, phrases, observation: Mapping[str, Any] | None = None) -> np.ndarray:
        return self.segment_batch([rgb], [phrases], [observation])[0]

    def segment_batch(self, rgbs, phrases, observations=None) -> list[np.ndarray]:
        stream = str(((observations or [None])[0] or {}).get(SENSOR_NAME_KEY, "default"))
        objects = self.segment_objects(rgbs, phrases, stream)
        return [self._union(rgb, objs) for rgb, objs in zip(rgbs, objects, strict=True)]


def phrase_scores(probs, spans, box_threshold: float, text_threshold: float):
    """Per query box: (score, phrase index, keep) from token probabilities (Q, T).

    As in Grounding DINO's post-processing, ``text_threshold`` decides which text a box stands for: a box
    matches a phrase only when every token of the phrase passes it (the whole phrase is recognised, not
    one word of it); ``box_threshold`` then applies to the phrase's best token.
    """
    import torch

    best = torch.stack([probs[:, s].max(dim=1).values for s in spans], dim=1)  # (Q, P)
    whole = torch.stack([probs[:, s].min(dim=1).values for s in spans], dim=1) >= text_threshold
    score, which = best.masked_fill(~whole, 0.0).max(dim=1)
    return score, which, (score >= box_threshold) & whole.any(dim=1)


def _phrase_token_spans(
    tokenizer, text: str, phrases: Sequence[str], max_len: int
) -> list[tuple[int, list[int]]]:
    """(phrase index, token positions) of each phrase in ``text`` (``"a. b."``) that has tokens within
    ``max_len``, from the fast tokenizer's offsets; a phrase without tokens is left out, keeping the others'
    indices."""
    enc = tokenizer(text, return_offsets_mapping=True)
    spans, start = [], 0
    for k, p in enumerate(phrases):
        p = p.strip().lower()
        lo = text.find(p, start)
        hi = lo + len(p)
        start = hi
        idx = [
            t
            for t, (a, b) in enumerate(enc["offset_mapping"])
            if b > a and a >= lo and b <= hi and t < max_len
        ]
        if idx:
            spans.append((k, idx))
    return spans


def _gray(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def _track(prev_gray: np.ndarray, gray: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Shift ``mask`` by the median sparse optical flow of corners inside it (the mask is kept if lost)."""
    if not mask.any():
        return mask
    pts = cv2.goodFeaturesToTrack(prev_gray, 50, 0.01, 3, mask=mask.astype(np.uint8))
    if pts is None:
        return mask
    new, status, _ = cv2.calcOpticalFlowPyrLK(prev_gray, gray, pts, None, winSize=(15, 15), maxLevel=2)
    ok = status.flatten() == 1
    if not ok.any():
        return mask
    dx, dy = np.median((new - pts)[ok].reshape(-1, 2), axis=0)
    shift = np.float32([[1, 0, dx], [0, 1, dy]])
    h, w = mask.shape
    return cv2.warpAffine(mask.astype(np.uint8), shift, (w, h), flags=cv2.INTER_NEAREST).astype(bool)
