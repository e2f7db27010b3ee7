"""Size and CPU speed of the learned agents, measured in one run so that their ratios are comparable.

    .venv/bin/python bench/bench_agents.py [--agents transfuser,...] [--repeats 20] [--steps 10]

Per agent: parameters of the shared perception trunk and of the rest (the planning head); batch-1
inference latency (median of ``--repeats``) with 1 and 2 torch threads, and of the shipped ONNX export on
ONNX Runtime (one thread, as eval runs it); and the time of one training step at batch 32 (forward, loss,
backward, clipping, AdamW) with 1 and 2 threads, as median seconds and samples/s. Inputs are random tensors of the feature and target shapes; the agents are timed interleaved,
repeat by repeat, so that load on a shared machine hits all of them alike.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from navsim_lite.agent import torch_generator
from navsim_lite.agents.perception.decoder import Perception
from navsim_lite.inference.onnx_runtime import OnnxPlanner
from navsim_lite.registry import resolve_agent_class
from navsim_lite.training.protocol import PROTOCOL, TrainingSchedule

AGENTS = [
    "transfuser",
    "diffusiondrive",
    "diffe2e",
]
THREAD_COUNTS = (1, 2)


def random_batch(batch: int, config, rng: np.random.Generator) -> tuple[dict, dict]:
    """Features and targets of the contract's shapes and value ranges."""
    perception = config.perception
    rows, cols = perception.bev_semantic_size
    features = {
        "camera": rng.integers(0, 256, (batch, 3, 64, 256)),
        "lidar_bev": rng.integers(0, 6, (batch, 1, *perception.lidar_size)) / 5,
        "status": rng.normal(size=(batch, perception.status_dim)),
    }
    targets = {
        "trajectory": np.cumsum(rng.uniform(0.0, 5.0, (batch, 8, 3)), axis=1) * [1.0, 0.1, 0.01],
        "agent_boxes": rng.uniform(-30, 30, (batch, perception.num_agents, 5)),
        "agent_valid": rng.integers(0, 2, (batch, perception.num_agents)),
        "bev_semantic": rng.integers(0, perception.bev_classes, (batch, rows, cols)),
    }
    return _float_tensors(features), _float_tensors(targets)


def _float_tensors(arrays: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {key: torch.as_tensor(value, dtype=torch.float32) for key, value in arrays.items()}


class Bench:
    """One agent with its random inputs and optimiser."""

    def __init__(self, name: str, rng: np.random.Generator):
        torch.manual_seed(0)
        cls = resolve_agent_class(name)
        self.name, self.agent = name, cls(cls.config_class())
        model = self.agent.model
        trunk = next(m for m in model.modules() if isinstance(m, Perception))
        self.trunk_parameters = sum(p.numel() for p in trunk.parameters())
        self.head_parameters = sum(p.numel() for p in model.parameters()) - self.trunk_parameters
        self.one = random_batch(1, self.agent.config, rng)
        self.batch = random_batch(PROTOCOL.batch_size, self.agent.config, rng)
        self.agent.fit_data_statistics(self.batch[1]["trajectory"].numpy())
        optimizers = self.agent.optimizers(TrainingSchedule(epochs=1, steps_per_epoch=1000))
        self.optimizer = optimizers[0] if isinstance(optimizers, tuple) else optimizers
        self.onnx = OnnxPlanner(cls.shipped_onnx())
        self.onnx_features = {key: value.numpy() for key, value in self.one[0].items()}
        self.onnx_latency: list[float] = []
        self.latency: dict[int, list[float]] = {n: [] for n in THREAD_COUNTS}
        self.step: dict[int, list[float]] = {n: [] for n in THREAD_COUNTS}

    def infer(self) -> float:
        self.agent.model.eval()
        start = time.perf_counter()
        with torch.no_grad():
            self.agent.forward(self.one[0], generators=[torch_generator(0)])
        return time.perf_counter() - start

    def infer_onnx(self) -> float:
        start = time.perf_counter()
        self.onnx.predictions(self.onnx_features, [0])
        return time.perf_counter() - start

    def train_step(self) -> float:
        features, targets = self.batch
        self.agent.model.train()
        generators = [torch_generator(i) for i in range(PROTOCOL.batch_size)]
        start = time.perf_counter()
        self.optimizer.zero_grad(set_to_none=True)
        predictions = self.agent.forward(features, targets, generators)
        self.agent.compute_loss(features, targets, predictions)["loss"].backward()
        torch.nn.utils.clip_grad_norm_(self.agent.model.parameters(), PROTOCOL.gradient_clip_norm)
        self.optimizer.step()
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", default=",".join(AGENTS), help="comma-separated agent names")
    parser.add_argument("--repeats", type=int, default=20, help="batch-1 inferences per thread count")
    parser.add_argument("--steps", type=int, default=10, help="batch-32 training steps per thread count")
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    benches = [Bench(name, rng) for name in args.agents.split(",")]
    for bench in benches:
        bench.infer_onnx()
    for _ in range(args.repeats):
        for bench in benches:
            bench.onnx_latency.append(bench.infer_onnx())
    for threads in THREAD_COUNTS:
        torch.set_num_threads(threads)
        for bench in benches:  # warm-up: first calls allocate and pick kernels
            bench.infer()
            bench.train_step()
        for _ in range(args.repeats):
            for bench in benches:
                bench.latency[threads].append(bench.infer())
        for _ in range(args.steps):
            for bench in benches:
                bench.step[threads].append(bench.train_step())

    base = benches[0]
    print(f"torch {torch.__version__}; medians of {args.repeats} inferences and {args.steps} training steps")
    print(f"{'agent':<16}{'trunk params':>13}{'head params':>12}", end="")
    for threads in THREAD_COUNTS:
        print(f"{f'b1 ms {threads}t':>12}{f'b32 s {threads}t':>12}{'samples/s':>10}", end="")
    print(f"{'x b1 ' + base.name:>18}{'x b32 ' + base.name:>18}{'b1 ms onnx':>12}{'x onnx':>8}")
    for bench in benches:
        print(f"{bench.name:<16}{bench.trunk_parameters:>13,}{bench.head_parameters:>12,}", end="")
        for threads in THREAD_COUNTS:
            latency, step = np.median(bench.latency[threads]), np.median(bench.step[threads])
            print(f"{latency * 1e3:>12.1f}{step:>12.3f}{PROTOCOL.batch_size / step:>10.0f}", end="")
        threads = THREAD_COUNTS[-1]
        latency_ratio = np.median(bench.latency[threads]) / np.median(base.latency[threads])
        step_ratio = np.median(bench.step[threads]) / np.median(base.step[threads])
        onnx = np.median(bench.onnx_latency)
        print(
            f"{latency_ratio:>18.2f}{step_ratio:>18.2f}{onnx * 1e3:>12.1f}{onnx / np.median(base.onnx_latency):>8.2f}"
        )


if __name__ == "__main__":
    main()
