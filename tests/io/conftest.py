"""Logs shared by the io tests: built once, written once per session (tests copy before they edit)."""

from __future__ import annotations

import pytest

from navsim_lite.io import write_log
from tests.fixtures.roads import junction_road_log


@pytest.fixture(scope="session")
def small_log():
    return junction_road_log()


@pytest.fixture(scope="session")
def small_log_path(small_log, tmp_path_factory):
    return write_log(small_log, tmp_path_factory.mktemp("logs") / f"{small_log.name}.mcap")


@pytest.fixture(scope="session")
def long_log():
    """20 s at 10 Hz: a scene window is a third of the log."""
    return junction_road_log("long-000001", num_ticks=200, num_tracks=40, num_segments=3)


@pytest.fixture(scope="session")
def long_log_path(long_log, tmp_path_factory):
    return write_log(long_log, tmp_path_factory.mktemp("logs") / f"{long_log.name}.mcap")
