"""hub.push: the run's policy folder (and the dataset on request) goes to the hub through huggingface_hub's
HfApi calls, checked before training; tested against a fake API object, offline."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest
from huggingface_hub.errors import RevisionNotFoundError

from omnivla.training import entry, hub
from tests.conftest import compose_config


class FakeHfApi:
    """Records what would reach the hub; uploaded folders are listed at upload time."""

    def __init__(self, whoami_error: Exception | None = None) -> None:
        self.whoami_error = whoami_error
        self.calls: list[tuple[str, dict]] = []

    def whoami(self):
        if self.whoami_error is not None:
            raise self.whoami_error
        return {"name": "tester"}

    def create_repo(self, **kwargs):
        self.calls.append(("create_repo", kwargs))

    def upload_folder(self, **kwargs):
        files = sorted(
            str(p.relative_to(kwargs["folder_path"])) for p in Path(kwargs["folder_path"]).rglob("*")
        )
        self.calls.append(("upload_folder", kwargs | {"files": files}))
        return f"https://huggingface.co/{kwargs['repo_id']}/commit/0"

    def delete_tag(self, repo_id, **kwargs):
        self.calls.append(("delete_tag", {"repo_id": repo_id, **kwargs}))
        request = httpx.Request("DELETE", f"https://huggingface.co/api/datasets/{repo_id}/tag")
        raise RevisionNotFoundError("no such tag", response=httpx.Response(404, request=request))

    def create_tag(self, repo_id, **kwargs):
        self.calls.append(("create_tag", {"repo_id": repo_id, **kwargs}))


def test_a_run_pushes_its_policy_folder_and_dataset(tiny_overrides, tmp_path, monkeypatch):
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    api = FakeHfApi()
    monkeypatch.setattr(hub, "hub_api", lambda: api)
    overrides = ["hub.push=true", "hub.repo_id=me/omnivla-thermal", "hub.dataset_repo_id=me/tabletop"]
    entry.run(compose_config([*tiny_overrides, *overrides], out_dir=tmp_path / "run"))
    names = [name for name, _ in api.calls]
    assert names == [
        "create_repo",
        "upload_folder",
        "create_repo",
        "upload_folder",
        "delete_tag",
        "create_tag",
    ]
    (_, repo), (_, policy), (_, data_repo), (_, data), _, (_, tag) = api.calls
    assert repo == {"repo_id": "me/omnivla-thermal", "repo_type": "model", "private": True, "exist_ok": True}
    assert policy["repo_id"] == "me/omnivla-thermal" and policy["repo_type"] == "model"
    assert Path(policy["folder_path"]) == tmp_path / "run" / "policy"
    assert {"config.json", "model.safetensors", "policy_preprocessor.json"} <= set(policy["files"])
    assert data_repo["repo_type"] == "dataset" and data["repo_id"] == "me/tabletop"
    assert "meta/info.json" in data["files"] and data["ignore_patterns"] == ["images/"]
    assert tag == {"repo_id": "me/tabletop", "tag": "v3.0", "repo_type": "dataset"}


def test_push_is_checked_before_training(tiny_overrides, tmp_path, monkeypatch):
    """Offline, without a login or without a repo id, the run fails in seconds naming the fix, before any
    training output exists."""
    monkeypatch.setattr(hub, "hub_api", lambda: FakeHfApi(whoami_error=OSError("network unreachable")))
    cases = [
        (["hub.push=true", "hub.repo_id=me/x"], "1", "HF_HUB_OFFLINE is set"),
        (["hub.push=true", "hub.repo_id=me/x"], None, "hf auth login"),
        (["hub.push=true"], None, "hub.repo_id=<user or org>/<name>"),
        (["hub.push=true", "hub.repo_id=me/x", "hub.dataset_repo_id=nameonly"], None, "hub.dataset_repo_id"),
        (["hub.dataset_repo_id=me/d"], None, "hub.push=false"),
        (["+hub.repo=me/x"], None, "unknown key"),
    ]
    for i, (overrides, offline, message) in enumerate(cases):
        if offline is None:
            monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
        else:
            monkeypatch.setenv("HF_HUB_OFFLINE", offline)
        run_dir = tmp_path / f"run{i}"
        run_dir.mkdir()  # as Hydra makes it
        with pytest.raises(hub.HubError, match=message):
            entry.run(compose_config([*tiny_overrides, *overrides], out_dir=run_dir))
        assert sorted(p.name for p in run_dir.iterdir()) == ["FAILED.txt"]  # nothing trained


def test_a_folder_that_is_not_a_policy_or_dataset_is_not_pushed(tmp_path):
    settings = hub.HubSettings(push=True, repo_id="me/x", dataset_repo_id="me/d")
    api = FakeHfApi()
    with pytest.raises(hub.HubError, match="config.json"):
        hub.push_policy(tmp_path, settings, api)
    with pytest.raises(hub.HubError, match="meta/info.json"):
        hub.push_dataset(tmp_path, settings, api)
    assert api.calls == []
