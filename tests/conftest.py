"""Shared fixtures: every test writes its decomposition cache to a temporary folder."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("CHAIRPREP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))
