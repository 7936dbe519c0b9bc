"""Shared pytest fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def shared_maps_dir() -> Path:
    """The shared real-map folder (../shared/maps, or $TAIPHERO_SHARED_MAPS); skips if absent."""
    env = os.environ.get("TAIPHERO_SHARED_MAPS")
    path = Path(env) if env else REPO_ROOT.parent / "shared" / "maps"
    if not path.is_dir():
        how = "TAIPHERO_SHARED_MAPS" if env else "default location"
        pytest.skip(f"shared maps folder {path} not found ({how}); set TAIPHERO_SHARED_MAPS")
    return path
