"""Suite-wide settings: one thread for every numeric library, torch included (these machines have 2
cores, and tests run in parallel), and the location of ../shared beside the checkout."""

from __future__ import annotations

import os
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = Path(os.environ.get("NAVSIM_LITE_SHARED", REPO_ROOT.parent / "shared"))


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """../shared beside the checkout; tests that need it skip with a clear message where it is absent."""
    if not SHARED_DIR.is_dir():
        pytest.skip(f"../shared not found at {SHARED_DIR} (set NAVSIM_LITE_SHARED to its location)")
    return SHARED_DIR


@pytest.fixture(scope="session")
def bundled_scenes(tmp_path_factory) -> Path:
    """The first log of the bundled default scenes (split ``mini``, generated with the bundled seeds):
    what a new user evaluates on, in a fifth of the time."""
    from navsim_lite.scenes.default import DEFAULT_SPLIT
    from navsim_lite.scenes.splits import generate_split

    out = tmp_path_factory.mktemp("bundled")
    assert not [r.error for r in generate_split(DEFAULT_SPLIT, out, num_logs=1) if r.error]
    return out


@pytest.fixture(scope="session")
def bundled_metric_cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("bundled_metric_cache")


@pytest.fixture(scope="session")
def shipped_road_log():
    """A two-lane road with a lead car and an oncoming one, its sensors registered: what the shipped
    agents' tests plan on (tests/inference/shipped_inputs.py builds it)."""
    from navsim_lite.sensors import register_log
    from tests.inference.shipped_inputs import road_log

    log = road_log()
    register_log(log)
    return log
