"""A road log and a planning helper for the shipped agents' tests, importable without torch (the
no-torch subprocess of test_onnx.py imports it)."""

from __future__ import annotations

import numpy as np

from tests.fixtures.roads import car, log_on_map, walkway_road_map

SHIPPED = ("ego_status_mlp", "transfuser", "diffusiondrive", "diffe2e")


def road_log():
    return log_on_map(
        walkway_road_map(),
        ego_start=(0.0, -1.75, 0.0),
        ego_speed=8.0,
        objects=[car("lead", 25.0, -1.75), car("oncoming", 40.0, 1.75, np.pi)],
        name="onnx-0001",
    )


def plan(agent, log, seeds):
    """The agent's plans for the first ``len(seeds)`` tokens of ``log``, one seed each."""
    tokens = log.tokens()[: len(seeds)]
    return agent.compute_trajectory([log.scene(t).agent_input(agent.sensors) for t in tokens], seeds=seeds)
