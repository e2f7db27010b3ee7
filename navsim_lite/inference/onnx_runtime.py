"""Running an exported plan graph on ONNX Runtime (CPU), with no torch installed.

A graph made by `navsim_lite.inference.export` takes the agent's features (batch 1) and, for a diffusion
agent, its start noise ``noise (1, count, *shape)`` (`token_start_noise`), and returns the plan outputs of `navsim_lite.agent.PLAN_OUTPUTS`. Its
metadata says which agent and configuration it was exported from and how a token's noise is drawn.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.inference.noise import token_start_noise

NOISE_INPUT = "noise"
# metadata keys (ONNX metadata_props) written by the export and read here
AGENT_KEY = "navsim_lite.agent"
CONFIG_KEY = "navsim_lite.config"
NOISE_DRAWS_KEY = "navsim_lite.noise_draws"  # JSON [count, [shape...]] per token, or null
CHECKPOINT_KEY = "navsim_lite.checkpoint_sha256"
DEVIATION_KEY = "navsim_lite.max_plan_deviation_m"
# configuration fields that select how weights are found and run, not what the network computes
RUNTIME_FIELDS = ("use_shipped_checkpoint", "runtime")


def network_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """A configuration dict without `RUNTIME_FIELDS`: what must equal the exported one."""
    return {key: value for key, value in config.items() if key not in RUNTIME_FIELDS}


def _session(path: Path):
    try:
        import onnxruntime
    except ModuleNotFoundError:
        raise InputError(
            f"{path}: running an exported model needs onnxruntime (pip install onnxruntime)"
        ) from None
    options = onnxruntime.SessionOptions()
    # one thread: the evaluation's parallelism is its worker processes, and a fixed thread count keeps
    # every token's plan the same for any number of workers
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.log_severity_level = 3  # errors only: its optimiser's notes (ops it cannot fold) are not ours
    try:
        return onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as error:  # a truncated or foreign file: say which, no traceback
        raise InputError(f"{path}: not a readable ONNX model ({error})") from None


class OnnxPlanner:
    """An exported plan graph on ONNX Runtime: batched features in, plan outputs out, one token at a time
    (the graph has batch 1, so a token's plan never depends on the batch it came in)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.session = _session(self.path)
        self.metadata = dict(self.session.get_modelmeta().custom_metadata_map)
        missing = [key for key in (AGENT_KEY, CONFIG_KEY, NOISE_DRAWS_KEY) if key not in self.metadata]
        if missing:
            raise InputError(f"{self.path}: metadata: no {missing[0]!r} (not made by navsim-lite export?)")
        self.agent = self.metadata[AGENT_KEY]
        self.config = json.loads(self.metadata[CONFIG_KEY])
        draws = json.loads(self.metadata[NOISE_DRAWS_KEY])
        self.noise_draws = None if draws is None else (int(draws[0]), tuple(int(n) for n in draws[1]))
        self.feature_names = [item.name for item in self.session.get_inputs() if item.name != NOISE_INPUT]
        self.output_names = [item.name for item in self.session.get_outputs()]

    def predictions(self, features: Mapping[str, np.ndarray], seeds: Sequence[int]) -> dict[str, np.ndarray]:
        """Plan outputs ``{name: (B, ...)}`` for batched ``features`` and one seed per token."""
        missing = [name for name in self.feature_names if name not in features]
        if missing:
            raise InputError(f"{self.path}: the model reads feature {missing[0]!r}, which was not built")
        noise = token_start_noise(self.noise_draws, seeds)
        rows = []
        for index in range(len(seeds)):
            feeds = {
                name: np.asarray(features[name][index : index + 1], dtype=np.float32)
                for name in self.feature_names
            }
            if noise is not None:
                feeds[NOISE_INPUT] = noise[index : index + 1]
            rows.append(self.session.run(self.output_names, feeds))
        return {name: np.concatenate([row[i] for row in rows]) for i, name in enumerate(self.output_names)}


__all__ = ["NOISE_INPUT", "OnnxPlanner", "network_config"]
