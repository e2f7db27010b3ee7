"""A small scene folder on disk (three fixture logs as .mcap, a split index) for end-to-end tests."""

from __future__ import annotations

import pytest

from tests.fixtures.roads import write_scene_dir


@pytest.fixture(scope="session")
def scene_dir(tmp_path_factory):
    return write_scene_dir(tmp_path_factory.mktemp("scenes"))


@pytest.fixture(scope="session")
def metric_cache_dir(tmp_path_factory):
    """One metric cache for the session: entries are keyed by scene content, so runs share them."""
    return tmp_path_factory.mktemp("metric_cache")
