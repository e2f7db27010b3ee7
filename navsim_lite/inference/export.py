"""Exporting a shipped agent's torch network to ONNX (`navsim-lite export`): the plan graph with its
metadata, checked against torch on real tokens before it is written.

The graph is `ShippedModelAgent.plan` at batch 1: the agent's features (sorted by name) and, for a
diffusion agent, its start noise ``noise (1, count, *shape)`` in, `navsim_lite.agent.PLAN_OUTPUTS` out.
The sampler's loop (2 DDIM steps, say) is unrolled into the graph, so the exported configuration is the
only one the graph runs; its metadata records that configuration, and the shipped agent falls back to
torch for any other (`ShippedModelAgent.initialize`). Needs the learning extra (torch, onnx, onnxscript).
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from navsim_lite.agent import PLAN_OUTPUTS, collate, collate_arrays, torch_generator
from navsim_lite.errors import InputError
from navsim_lite.evaluation.results import atomic_write_bytes, file_sha256
from navsim_lite.inference import onnx_runtime
from navsim_lite.inference.noise import token_start_noise
from navsim_lite.inference.shipped import ShippedModelAgent
from navsim_lite.registry import config_to_dict
from navsim_lite.scene import AgentInput

# The bar for "the ONNX model is the torch model": plans equal to 1e-4 m (and rad) on real tokens.
PLAN_TOLERANCE = 1e-4
OPSET = 18


@dataclass(frozen=True)
class ExportReport:
    path: Path
    tokens: int
    max_deviation: float  # largest |ONNX - torch| over every pose value of every mode and token
    seconds: float


class _PlanGraph(nn.Module):
    """`ShippedModelAgent.plan` with positional tensors in and a tuple out, as the exporter traces it."""

    def __init__(self, agent: ShippedModelAgent, feature_names: Sequence[str], outputs: Sequence[str]):
        super().__init__()
        self.agent = agent
        self.network = agent.model  # registers the parameters with this module
        self.feature_names = list(feature_names)
        self.outputs = list(outputs)

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, ...]:
        features = dict(zip(self.feature_names, inputs, strict=False))
        noise = inputs[len(self.feature_names)] if len(inputs) > len(self.feature_names) else None
        planned = self.agent.plan(features, noise)
        return tuple(planned[name] for name in self.outputs)


def export_agent(
    agent: ShippedModelAgent,
    out: Path,
    agent_inputs: Sequence[AgentInput],
    seeds: Sequence[int],
    checkpoint: Path,
) -> ExportReport:
    """Export ``agent``'s network (weights already loaded from ``checkpoint``) to ``out``: traced on the
    first input, checked on all of them (ONNX Runtime with `token_start_noise` against the torch agent
    with its generators, the path its published scores came from), written atomically only when every
    plan agrees to `PLAN_TOLERANCE`."""
    import onnx

    started = time.perf_counter()
    if not agent_inputs or len(agent_inputs) != len(seeds):
        raise InputError("export needs at least one token, and one seed per token")
    agent.model.eval()
    samples = [agent.compute_features(agent_input) for agent_input in agent_inputs]
    feature_names = sorted(samples[0])
    draws = agent.start_noise_draws
    example = collate(samples[:1])
    noise = token_start_noise(draws, seeds[:1])
    arguments = [example[name] for name in feature_names]
    if noise is not None:
        arguments.append(torch.from_numpy(noise))
    with torch.no_grad():
        planned = agent.plan(
            dict(zip(feature_names, arguments, strict=False)), arguments[-1] if draws else None
        )
    outputs = [name for name in PLAN_OUTPUTS if name in planned]
    graph = _PlanGraph(agent, feature_names, outputs).eval()
    input_names = [*feature_names, *([onnx_runtime.NOISE_INPUT] if noise is not None else [])]
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)  # its notes on optional torchvision ops
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # the exporter's notes on its own internals
        program = torch.onnx.export(
            graph,
            tuple(arguments),
            input_names=input_names,
            output_names=outputs,
            opset_version=OPSET,
            dynamo=True,
            verbose=False,
        )
    proto = program.model_proto
    metadata = {
        onnx_runtime.AGENT_KEY: agent.name,
        onnx_runtime.CONFIG_KEY: json.dumps(config_to_dict(agent.config), sort_keys=True),
        onnx_runtime.NOISE_DRAWS_KEY: json.dumps(None if draws is None else [draws[0], list(draws[1])]),
        onnx_runtime.CHECKPOINT_KEY: file_sha256(checkpoint),
    }
    onnx.helper.set_model_props(proto, metadata)
    candidate = out.with_name(out.name + ".candidate")
    atomic_write_bytes(candidate, proto.SerializeToString())
    try:
        deviation = _max_deviation(agent, onnx_runtime.OnnxPlanner(candidate), samples, seeds)
    finally:
        candidate.unlink(missing_ok=True)
    if not deviation <= PLAN_TOLERANCE:
        raise InputError(
            f"export of {agent.name!r}: ONNX Runtime's plans differ from torch's by {deviation:.2e} "
            f"(> {PLAN_TOLERANCE:g}); nothing written"
        )
    onnx.helper.set_model_props(proto, {**metadata, onnx_runtime.DEVIATION_KEY: f"{deviation:.3e}"})
    atomic_write_bytes(out, proto.SerializeToString())
    return ExportReport(out, len(samples), deviation, time.perf_counter() - started)


def _max_deviation(agent: ShippedModelAgent, planner, samples, seeds) -> float:
    with torch.no_grad():
        reference = agent.forward(collate(samples), generators=[torch_generator(s) for s in seeds])
    exported = planner.predictions(collate_arrays(samples), seeds)
    return max(
        float(np.abs(exported[name] - reference[name].double().numpy()).max())
        for name in planner.output_names
    )


__all__ = ["PLAN_TOLERANCE", "ExportReport", "export_agent"]
