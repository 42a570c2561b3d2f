"""Reading precomputed sensor images (written by :mod:`omnivla.data.precompute`): the manifest that keys
them to a pipeline's settings, and the metadata view that hides them from the policy's features."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from omnivla.perception.pipeline import SensorPipeline
from omnivla.perception.samples import PRECOMPUTED_PREFIX

log = logging.getLogger(__name__)

MANIFEST = "omnivla_precompute.json"


class PrecomputeError(RuntimeError):
    """Precompute could not finish; the partial output is left aside (never published) for a rerun."""


def read_manifest(root: str | Path) -> dict | None:
    path = Path(root) / "meta" / MANIFEST
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PrecomputeError(
            f"{path} is not valid JSON ({exc.msg}); delete the folder and precompute again"
        ) from None


def precomputed_matches(root: str | Path | None, pipeline: SensorPipeline) -> bool:
    """True when ``root`` holds images precomputed with exactly this pipeline's settings."""
    if root is None:
        return False
    manifest = read_manifest(root)
    if manifest is None:
        return False
    if manifest.get("fingerprint") != pipeline.fingerprint():
        log.warning(
            "dataset %s has precomputed images for other settings (fingerprint %s, this run %s): "
            "they are not used; images are computed on the fly. Precompute again for these settings.",
            root,
            manifest.get("fingerprint"),
            pipeline.fingerprint(),
        )
        return False
    log.info("dataset %s: reading images precomputed for these settings (%s)", root, manifest["fingerprint"])
    return True


class PolicyMetadata:
    """LeRobotDatasetMetadata as the policy sees it: precomputed streams hidden from ``features``,
    ``camera_keys`` and ``stats`` (they replace computed sensor images, they are not extra cameras)."""

    def __init__(self, meta) -> None:
        self._meta = meta

    def __getattr__(self, name: str) -> Any:
        return getattr(self._meta, name)

    @property
    def features(self) -> dict:
        return {k: v for k, v in self._meta.features.items() if not k.startswith(PRECOMPUTED_PREFIX)}

    @property
    def camera_keys(self) -> list[str]:
        return [k for k in self._meta.camera_keys if not k.startswith(PRECOMPUTED_PREFIX)]

    @property
    def stats(self) -> dict:
        stats = self._meta.stats or {}
        return {k: v for k, v in stats.items() if not k.startswith(PRECOMPUTED_PREFIX)}
