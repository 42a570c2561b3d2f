"""User paths: ``~`` and environment variables expand; an unset variable is an error naming the field."""

from __future__ import annotations

import pytest

from omnivla.paths import optional_user_path, user_path


def test_home_and_variables_expand(monkeypatch, tmp_path):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("DATA", "/srv/data")
    assert user_path("~/w/smolvla") == f"{tmp_path}/w/smolvla"
    assert user_path("$DATA/set") == "/srv/data/set"
    assert user_path("${DATA}/set") == "/srv/data/set"
    assert user_path("lerobot/smolvla_base") == "lerobot/smolvla_base"  # a hub id is unchanged
    assert optional_user_path(None) is None


def test_an_unset_variable_names_the_field(monkeypatch):
    monkeypatch.delenv("OMNIVLA_NOT_SET", raising=False)
    with pytest.raises(ValueError, match=r"data\.root.*OMNIVLA_NOT_SET"):
        user_path("$OMNIVLA_NOT_SET/set", "data.root")
