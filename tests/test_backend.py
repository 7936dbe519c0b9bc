"""Taichi's set-up: a lock file left by a killed process does not disable its cache."""

import os
import time

from taiphero.core import backend


def test_a_stale_cache_lock_is_removed_and_a_fresh_one_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("TI_OFFLINE_CACHE_FILE_PATH", str(tmp_path))
    lock = tmp_path / "ticache.lock"
    assert not backend.clear_stale_cache_lock()  # none there
    lock.touch()
    assert not backend.clear_stale_cache_lock()  # just taken: another process holds it
    assert lock.exists()
    old = time.time() - backend.STALE_LOCK_S - 5
    os.utime(lock, (old, old))
    assert backend.clear_stale_cache_lock()
    assert not lock.exists()
