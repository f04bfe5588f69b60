"""Shared fixtures."""

import pytest


@pytest.fixture(scope="module")
def scene_cache(tmp_path_factory):
    """One scene cache per test session (``$SCENE_CACHE_DIR``), shared by the closed-loop tests."""
    path = tmp_path_factory.getbasetemp() / "closed_loop_scene_cache"
    path.mkdir(exist_ok=True)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SCENE_CACHE_DIR", str(path))
        yield path
