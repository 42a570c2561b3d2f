"""Sharing a run on the Hugging Face hub: the exported policy folder (and, on request, the dataset it trained
on) uploaded with huggingface_hub's own ``HfApi``, as lerobot uploads its policies and datasets.

Everything a push needs (a repo id, network, a login) is checked before training starts, so a run that
cannot push fails in seconds, not after the fit; the policy folder is written either way.
"""

from __future__ import annotations

import contextlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

_TRUE = {"1", "on", "yes", "true"}  # huggingface_hub's reading of HF_HUB_OFFLINE


class HubError(RuntimeError):
    """A push that cannot happen: the message says which setting to change."""


@dataclass(frozen=True)
class HubSettings:
    """``hub:`` of conf/train.yaml."""

    push: bool = False
    repo_id: str | None = None
    private: bool = True
    dataset_repo_id: str | None = None

    @classmethod
    def from_config(cls, hub_cfg: Any) -> HubSettings:
        values = dict(hub_cfg or {})
        unknown = sorted(set(values) - set(cls.__dataclass_fields__))
        if unknown:
            raise HubError(f"hub: unknown key(s) {unknown}; keys: {', '.join(cls.__dataclass_fields__)}")
        return cls(**values)


def hub_api():
    """huggingface_hub's client (tests give a fake one instead)."""
    from huggingface_hub import HfApi

    return HfApi()


def _check_repo_id(value: str | None, key: str) -> None:
    if not value or value.count("/") != 1 or not all(value.split("/")):
        raise HubError(f"hub.push=true needs {key}=<user or org>/<name>, got {value!r}")


def check_can_push(settings: HubSettings, api) -> None:
    """Fail now, naming what to change, if the push at the end of training could not happen."""
    if not settings.push:
        if settings.dataset_repo_id:
            raise HubError("hub.dataset_repo_id is set but hub.push=false: set hub.push=true to push")
        return
    _check_repo_id(settings.repo_id, "hub.repo_id")
    if settings.dataset_repo_id is not None:
        _check_repo_id(settings.dataset_repo_id, "hub.dataset_repo_id")
    later = "the policy folder is written either way; push it later with `hf upload <repo_id> <run>/policy`"
    if os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in _TRUE:
        raise HubError(
            f"hub.push=true but HF_HUB_OFFLINE is set: unset it, or train with hub.push=false ({later})"
        )
    try:
        user = api.whoami()
    except Exception as exc:  # no network, no token, a revoked token: all say the same thing to the user
        raise HubError(
            f"hub.push=true but the hub cannot be reached or you are not logged in ({type(exc).__name__}: "
            f"{exc}); log in with `hf auth login`, or train with hub.push=false ({later})"
        ) from exc
    log.info(
        "will push to %s as %s", settings.repo_id, user.get("name", "?") if isinstance(user, dict) else user
    )


def push_policy(folder: str | Path, settings: HubSettings, api) -> str:
    """Upload the exported policy folder (lerobot format) to ``settings.repo_id``; returns the commit URL."""
    folder = Path(folder)
    if not (folder / "config.json").is_file():
        raise HubError(f"{folder} is not an exported policy folder (no config.json): nothing to push")
    api.create_repo(repo_id=settings.repo_id, repo_type="model", private=settings.private, exist_ok=True)
    commit = api.upload_folder(
        repo_id=settings.repo_id,
        folder_path=str(folder),
        repo_type="model",
        commit_message=f"OmniVLA policy from {folder.parent.name}",
    )
    log.info("pushed %s to https://huggingface.co/%s", folder, settings.repo_id)
    return str(commit)


def push_dataset(root: str | Path, settings: HubSettings, api) -> str:
    """Upload a LeRobotDataset folder to ``settings.dataset_repo_id`` as lerobot's ``push_to_hub`` does (no
    ``images/`` scratch folder; the revision tagged with the dataset format version, which lerobot's loader
    asks for)."""
    from huggingface_hub.errors import RevisionNotFoundError
    from lerobot.datasets.dataset_metadata import CODEBASE_VERSION

    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise HubError(f"{root} is not a LeRobotDataset (no meta/info.json): nothing to push")
    repo_id = settings.dataset_repo_id
    api.create_repo(repo_id=repo_id, repo_type="dataset", private=settings.private, exist_ok=True)
    commit = api.upload_folder(
        repo_id=repo_id, folder_path=str(root), repo_type="dataset", ignore_patterns=["images/"]
    )
    with contextlib.suppress(RevisionNotFoundError):  # the tag moves to this upload, as lerobot's does
        api.delete_tag(repo_id, tag=CODEBASE_VERSION, repo_type="dataset")
    api.create_tag(repo_id, tag=CODEBASE_VERSION, repo_type="dataset")
    log.info("pushed dataset %s to https://huggingface.co/datasets/%s", root, repo_id)
    return str(commit)
