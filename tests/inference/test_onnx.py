"""The shipped agents' ONNX models (`navsim-lite export`): what eval runs for the shipped weights, the same
plans as the torch networks to 1e-4 m, and all of it without torch installed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from navsim_lite.errors import InputError
from navsim_lite.evaluation.results import file_sha256
from navsim_lite.inference.onnx_runtime import CHECKPOINT_KEY, OnnxPlanner
from navsim_lite.registry import resolve_agent_class
from tests.inference.shipped_inputs import SHIPPED, plan

pytest.importorskip("onnxruntime")
torch = pytest.importorskip("torch")
torch.set_num_threads(1)

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", SHIPPED)
def test_the_shipped_onnx_model_plans_as_the_torch_network_does(name, shipped_road_log):
    cls = resolve_agent_class(name)
    path = cls.shipped_onnx()
    assert path.is_file() and path.stat().st_size <= 10 * 2**20, path
    # the export of the shipped weights, not of an earlier checkpoint
    assert OnnxPlanner(path).metadata[CHECKPOINT_KEY] == file_sha256(cls.shipped_checkpoint())

    exported, network = cls(), cls(cls.config_class(runtime="torch"))
    exported.initialize()
    network.initialize()
    assert exported.onnx is not None and network.onnx is None
    with pytest.raises(InputError, match="runtime=torch loads it"):
        getattr(exported, "model")  # noqa: B009 (the torch network holds no trained weights on this path)
    seeds = [3, 4, 5]
    for a, b in zip(
        plan(exported, shipped_road_log, seeds), plan(network, shipped_road_log, seeds), strict=True
    ):
        assert np.abs(a.poses - b.poses).max() <= 1e-4
        assert (a.modes is None) == (b.modes is None)
        if a.modes is not None:
            assert np.abs(a.modes - b.modes).max() <= 1e-4
            assert np.abs(a.mode_scores - b.mode_scores).max() <= 1e-4
    if name in ("diffusiondrive", "diffe2e"):  # the token's seed decides the noise
        again, other = plan(exported, shipped_road_log, [3])[0], plan(exported, shipped_road_log, [99])[0]
        assert np.array_equal(again.poses, plan(exported, shipped_road_log, [3])[0].poses)
        assert not np.allclose(again.poses, other.poses)


def test_another_configuration_runs_on_torch_and_runtime_onnx_refuses_it(tmp_path):
    from navsim_lite.agents.diffe2e.config import DiffE2EConfig

    cls = resolve_agent_class("diffe2e")
    three_steps = cls(DiffE2EConfig(num_inference_steps=3))
    three_steps.initialize()  # auto: the exported graph unrolls 2 steps, so torch runs this one
    assert three_steps.onnx is None
    with pytest.raises(InputError, match="num_inference_steps"):
        cls(DiffE2EConfig(num_inference_steps=3, runtime="onnx")).initialize()
    with pytest.raises(InputError, match="shipped model.onnx only"):
        cls(DiffE2EConfig(runtime="onnx")).initialize(cls.shipped_checkpoint())
    with pytest.raises(InputError, match="runtime=tensorrt"):
        cls(DiffE2EConfig(runtime="tensorrt"))


def test_a_foreign_or_damaged_onnx_file_is_a_clear_error(tmp_path):
    damaged = tmp_path / "model.onnx"
    damaged.write_bytes(resolve_agent_class("transfuser").shipped_onnx().read_bytes()[:5000])
    with pytest.raises(InputError, match="not a readable ONNX model"):
        OnnxPlanner(damaged)


# A process in which `import torch` fails, as on the default install (no learning extra).
WITHOUT_TORCH = """
import json, sys

class NoTorch:
    def find_spec(self, name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ModuleNotFoundError("No module named 'torch'", name="torch")

sys.meta_path.insert(0, NoTorch())
from navsim_lite.errors import InputError
from navsim_lite.registry import AgentSpec
from navsim_lite.sensors import register_log
from tests.inference.shipped_inputs import SHIPPED, plan, road_log

log = road_log()
register_log(log)
plans = {}
for name in SHIPPED:
    agent = AgentSpec(name).build()
    plans[name] = [p.poses.tolist() for p in plan(agent, log, [3, 4, 5])]
try:
    AgentSpec("transfuser", checkpoint="agents/transfuser/checkpoint.pt").build()
    refusal = None
except InputError as error:
    refusal = str(error)
print(json.dumps({"plans": plans, "refusal": refusal, "torch": "torch" in sys.modules}))
"""


def test_every_shipped_agent_plans_without_torch(shipped_road_log):
    done = subprocess.run(
        [sys.executable, "-c", WITHOUT_TORCH], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["torch"] is False
    for name in SHIPPED:
        network = resolve_agent_class(name)(resolve_agent_class(name).config_class(runtime="torch"))
        network.initialize()
        expected = [p.poses for p in plan(network, shipped_road_log, [3, 4, 5])]
        assert np.abs(np.array(result["plans"][name]) - np.array(expected)).max() <= 1e-4, name
    # a torch checkpoint needs the learning extra, and the message says so
    assert "navsim-lite[learning]" in result["refusal"]


@pytest.mark.slow
def test_export_writes_a_checked_graph_with_its_metadata(tmp_path, shipped_road_log):
    """A tiny DiffE2E with two samples per token (noise, modes and scores all go through the graph)."""
    from navsim_lite.inference.export import export_agent
    from tests.learned.test_diffe2e import tiny_config

    cls = resolve_agent_class("diffe2e")
    agent = cls(tiny_config(num_samples=2, runtime="torch"))
    checkpoint = tmp_path / "checkpoint.pt"
    torch.save(agent.checkpoint_payload(), checkpoint)
    tokens = shipped_road_log.tokens()[:2]
    inputs = [shipped_road_log.scene(t).agent_input(agent.sensors) for t in tokens]
    report = export_agent(agent, tmp_path / "model.onnx", inputs, [3, 4], checkpoint)
    assert report.max_deviation <= 1e-4 and report.tokens == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt", "model.onnx"]  # no candidate left

    planner = OnnxPlanner(report.path)
    assert planner.agent == "diffe2e" and planner.noise_draws == (2, (8, 3))
    assert planner.feature_names == ["camera", "lidar_bev", "status"]
    assert planner.output_names == ["trajectory", "trajectories", "scores"]
    assert planner.metadata[CHECKPOINT_KEY] == file_sha256(checkpoint)
    assert planner.config["num_samples"] == 2
