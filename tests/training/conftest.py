"""A scene folder with train and val splits, and feature and metric caches shared by the session."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)


@pytest.fixture(scope="session")
def training_scenes(tmp_path_factory):
    from tests.training.helpers import write_training_scenes

    return write_training_scenes(tmp_path_factory.mktemp("training-scenes"))


@pytest.fixture(scope="session")
def caches(tmp_path_factory):
    """``(feature cache, metric cache)`` folders: built once, read by every run of the session."""
    root = tmp_path_factory.mktemp("training-caches")
    return root / "features", root / "metric_cache"
