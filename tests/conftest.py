"""Shared pytest fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def real_tomato_view() -> Path:
    """The seed rig's recorded tomato view in ``../shared/data`` (never copied into the repo)."""
    path = SHARED_DATA / "real_tomato_view"
    if not path.is_dir():
        pytest.fail(f"the shared real-data folder is missing: {path}")
    return path
