"""The scene folder and metric cache of tests/evaluation, for the tests that use the real scorer."""

from tests.evaluation.conftest import metric_cache_dir, scene_dir

__all__ = ["metric_cache_dir", "scene_dir"]
