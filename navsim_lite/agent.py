"""The agent plugin API: what an agent declares, what it is given, and what it returns.

NAVSIM's ``AbstractAgent`` in shape (``name``, the sensors it needs, ``compute_trajectory``,
``requires_scene``, feature/target builders, ``forward``, loss, optimizers), with what NAVSIM's users
asked for (agents.md §2.5):

- `Agent.compute_trajectory` takes a *batch* of `AgentInput`s (and their `Scene`s for privileged agents);
- every token gets its own seed, so stochastic agents (diffusion, sampling) score reproducibly whatever the
  batch or worker it lands in: build generators with `numpy_generator` / `torch_generator`;
- a `Trajectory` may carry K scored modes besides the one that is driven;
- `forward(features, targets=None, generators=None)` and `compute_loss` returning a dict with ``"loss"``.

Torch is imported only inside the methods that need it, so rule-based agents and the evaluation runner
never pay for it.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.scene import AgentInput, Scene

if TYPE_CHECKING:  # pragma: no cover
    import torch

    from navsim_lite.training.feature_cache import FeatureCache
    from navsim_lite.training.protocol import TrainingSchedule

NUM_POSES = 8  # NAVSIM: 4 s at 0.5 s
INTERVAL_S = 0.5
# The predictions a plan is made of (`predictions_to_trajectories`): the driven poses (B, N, 3), and for a
# multi-modal agent every mode (B, K, N, 3) with its score (B, K).
PLAN_OUTPUTS = ("trajectory", "trajectories", "scores")


@dataclass(frozen=True)
class TrajectorySampling:
    num_poses: int = NUM_POSES
    interval_s: float = INTERVAL_S

    @property
    def horizon_s(self) -> float:
        return self.num_poses * self.interval_s


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A plan: ``poses (N, 3)`` (x, y, heading) of the rear axle in the current ego frame at
    ``interval_s, 2 * interval_s, ...`` after the current frame.

    Multi-modal agents may add ``modes (K, N, 3)`` and ``mode_scores (K,)``; ``poses`` is the mode that is
    driven and scored.
    """

    poses: np.ndarray
    interval_s: float = INTERVAL_S
    modes: np.ndarray | None = None
    mode_scores: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "poses", np.asarray(self.poses, dtype=np.float64))
        if (self.modes is None) != (self.mode_scores is None):
            raise InputError("Trajectory.modes and Trajectory.mode_scores go together")
        if self.modes is not None:
            object.__setattr__(self, "modes", np.asarray(self.modes, dtype=np.float64))
            object.__setattr__(
                self, "mode_scores", np.asarray(self.mode_scores, dtype=np.float64).reshape(-1)
            )
        self.validate()

    def validate(self) -> Trajectory:
        """Check shapes and values; raises `InputError`. The arrays stay writable, so the runner checks a
        plan again when it receives it: an agent may have written into it after building it."""
        poses = self.poses
        if poses.ndim != 2 or poses.shape[1] != 3 or len(poses) == 0:
            raise InputError(f"Trajectory.poses has shape {poses.shape}, expected (N, 3) with N >= 1")
        if not np.isfinite(poses).all():
            row = int(np.flatnonzero(~np.isfinite(poses).all(axis=1))[0])
            raise InputError(f"Trajectory.poses[{row}] is {poses[row].tolist()}: NaN or inf")
        if not 0 < float(self.interval_s) < math.inf:
            raise InputError(f"Trajectory.interval_s is {self.interval_s!r}, expected a finite number > 0")
        if self.modes is not None:
            modes, scores = self.modes, self.mode_scores
            if modes.ndim != 3 or modes.shape[1:] != poses.shape or len(scores) != len(modes):
                raise InputError(
                    f"Trajectory.modes has shape {modes.shape} and mode_scores {scores.shape}, "
                    f"expected (K, {len(poses)}, 3) and (K,)"
                )
            if not (np.isfinite(modes).all() and np.isfinite(scores).all()):
                raise InputError("Trajectory.modes or Trajectory.mode_scores contains NaN or inf")
        return self

    @property
    def num_modes(self) -> int:
        return 1 if self.modes is None else len(self.modes)


CAMERAS = ("cam_f0", "cam_l0", "cam_l1", "cam_l2", "cam_r0", "cam_r1", "cam_r2", "cam_b0")


@dataclass(frozen=True)
class SensorConfig:
    """Which sensors an agent reads, and at which history frames (0 = oldest, 3 = current).

    Loading sensors is the main runtime cost, so the runner hands the agent references to these alone
    (`Scene.agent_input(sensors)`): `load_sensors` loads or renders only them, and refuses more; for an
    agent that declares none it loads and renders nothing.
    """

    cameras: tuple[str, ...] = ()
    lidar: bool = False
    history_frames: tuple[int, ...] = (3,)

    def __post_init__(self):
        unknown = sorted(set(self.cameras) - set(CAMERAS))
        if unknown:
            raise InputError(
                f"SensorConfig.cameras: unknown camera {unknown[0]!r} (known: {', '.join(CAMERAS)})"
            )
        bad = [f for f in self.history_frames if not 0 <= f <= 3]
        if bad:
            raise InputError(f"SensorConfig.history_frames: frame {bad[0]} is outside 0..3")

    @classmethod
    def none(cls) -> SensorConfig:
        return cls()

    @property
    def needs_sensors(self) -> bool:
        return bool(self.cameras) or self.lidar


@dataclass
class AgentConfig:
    """Base of every agent's configuration dataclass; ``--set key=value`` overrides its fields."""


def token_seed(run_seed: int, token: str) -> int:
    """The seed of ``token`` in a run seeded ``run_seed``: a hash, so it depends on nothing else (not the
    batch, the worker or the order) and results are identical for any number of workers."""
    digest = hashlib.blake2b(f"{int(run_seed)}:{token}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") & (2**63 - 1)


def numpy_generator(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def torch_generator(seed: int) -> torch.Generator:
    import torch

    return torch.Generator().manual_seed(seed)


class FeatureBuilder:
    """Turns an `AgentInput` into named arrays (no ground truth). ``name`` and ``version`` key the feature
    cache, so two agents that share a builder share its cache; bump ``version`` whenever the output
    changes (values, keys, shapes or dtypes), which sets the cached arrays aside."""

    name: ClassVar[str] = ""
    version: ClassVar[int] = 1

    def compute_features(self, agent_input: AgentInput) -> dict[str, np.ndarray]:
        raise NotImplementedError


class TargetBuilder:
    """Turns a `Scene` (ground truth) into named training targets; ``name`` and ``version`` key the cache
    (bump ``version`` whenever the output changes)."""

    name: ClassVar[str] = ""
    version: ClassVar[int] = 1

    def compute_targets(self, scene: Scene) -> dict[str, np.ndarray]:
        raise NotImplementedError


class Agent:
    """Base of every driving agent.

    Subclasses set the class attributes, and either override `compute_trajectory` (rule-based agents) or
    provide a torch ``model`` and the training hooks (learned agents; the default `compute_trajectory` then
    builds features, runs `forward` without gradients and reads ``predictions["trajectory"] (B, N, 3)``,
    plus ``"trajectories" (B, K, N, 3)`` and ``"scores" (B, K)`` when the agent is multi-modal).
    """

    name: ClassVar[str] = ""
    config_class: ClassVar[type[AgentConfig]] = AgentConfig
    requires_scene: ClassVar[bool] = False  # privileged agents (human, PDM-Closed) also get the Scene
    sensors: ClassVar[SensorConfig] = SensorConfig()
    trajectory_sampling: ClassVar[TrajectorySampling] = TrajectorySampling()
    stochastic: ClassVar[bool] = False  # informative: the runner seeds every token either way
    # Where `compute_features` reads features built ahead (``eval --feature-cache``); the same arrays as
    # computing them, without rendering the sensors again.
    feature_cache: FeatureCache | None = None

    def __init__(self, config: AgentConfig | None = None):
        self.config = config if config is not None else self.config_class()
        self.model: torch.nn.Module | None = None

    # --- evaluation -----------------------------------------------------------------------------------
    def initialize(self, checkpoint: Path | None = None) -> None:
        """Called once per worker before the first batch: load weights here, not in ``__init__``."""
        if checkpoint is not None:
            self.load_checkpoint(checkpoint)

    def compute_trajectory(
        self,
        agent_inputs: Sequence[AgentInput],
        scenes: Sequence[Scene] | None = None,
        seeds: Sequence[int] | None = None,
    ) -> list[Trajectory]:
        """One `Trajectory` per input. ``scenes`` is given only to agents with ``requires_scene``;
        ``seeds[i]`` is the seed of ``agent_inputs[i]``'s token."""
        if self.model is None:
            raise NotImplementedError(f"agent {self.name!r} must override compute_trajectory or set a model")
        import torch

        seeds = seeds if seeds is not None else [0] * len(agent_inputs)
        features = collate([self.compute_features(x) for x in agent_inputs])
        self.model.eval()
        with torch.no_grad():
            predictions = self.forward(features, generators=[torch_generator(s) for s in seeds])
        return predictions_to_trajectories(predictions, self.trajectory_sampling.interval_s)

    # --- training hooks -------------------------------------------------------------------------------
    def feature_builders(self) -> list[FeatureBuilder]:
        return []

    def target_builders(self) -> list[TargetBuilder]:
        return []

    def compute_features(self, agent_input: AgentInput) -> dict[str, np.ndarray]:
        cache = self.feature_cache
        return _merge(
            b.compute_features(agent_input) if cache is None else cache.features_of(b, agent_input)
            for b in self.feature_builders()
        )

    def compute_targets(self, scene: Scene) -> dict[str, np.ndarray]:
        return _merge(b.compute_targets(scene) for b in self.target_builders())

    def forward(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor] | None = None,
        generators: Sequence[torch.Generator] | None = None,
    ) -> dict[str, torch.Tensor]:
        """Batched tensors in, ``{"trajectory": (B, N, 3), ...}`` out. ``targets`` are given while training
        (diffusion losses depend on noise drawn inside the model); ``generators`` one per sample."""
        raise NotImplementedError(f"agent {self.name!r} is not trainable")

    def compute_loss(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor],
        predictions: Mapping[str, torch.Tensor],
    ) -> dict[str, torch.Tensor]:
        """Named loss terms; ``"loss"`` is the one that is minimised."""
        raise NotImplementedError(f"agent {self.name!r} is not trainable")

    def optimizers(self, schedule: TrainingSchedule) -> Any:
        """``(optimizer, scheduler)`` for a run of ``schedule`` (scheduler stepped after every optimiser
        step; None for a constant rate), or a bare optimizer. The default is the protocol every learned
        agent shares (`navsim_lite.training.protocol`: AdamW, warm-up, cosine); override it only to depart
        from that protocol on purpose."""
        if self.model is None:
            raise NotImplementedError(f"agent {self.name!r} is not trainable")
        from navsim_lite.training.protocol import build_optimizer

        return build_optimizer(self.model.parameters(), schedule)

    @property
    def trainable(self) -> bool:
        return self.model is not None

    # --- checkpoints ----------------------------------------------------------------------------------
    def checkpoint_payload(self) -> dict[str, Any]:
        """What `navsim-lite train` saves: tensors and plain values only, so that loading needs no pickle."""
        if self.model is None:
            raise InputError(f"agent {self.name!r} has no model to save")
        return {"agent": self.name, "state_dict": self.model.state_dict()}

    def load_checkpoint(self, path: Path) -> None:
        path = Path(path)
        try:
            import torch
        except ModuleNotFoundError:
            raise InputError(
                f"--checkpoint {path}: torch weights need torch (pip install 'navsim-lite[learning]')"
            ) from None
        if self.model is None:
            raise InputError(f"--checkpoint {path}: agent {self.name!r} has no weights to load")
        if not path.is_file():
            raise InputError(f"--checkpoint {path}: no such file")
        try:
            payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as error:  # a corrupt or foreign file: say which and why, no traceback
            raise InputError(
                f"--checkpoint {path}: cannot be read as a weights-only torch file ({error})"
            ) from None
        if not isinstance(payload, dict) or "state_dict" not in payload:
            raise InputError(f"--checkpoint {path}: no 'state_dict' entry (not made by navsim-lite train?)")
        # Two agents may share a network's layout and so each other's weights, but not their meaning.
        if "agent" in payload and payload["agent"] != self.name:
            raise InputError(
                f"--checkpoint {path}: agent: holds the weights of agent {_short(payload['agent'])}, "
                f"not of {self.name!r}"
            )
        try:
            self.model.load_state_dict(payload["state_dict"])
        except RuntimeError as error:
            hint = _configuration_hint(payload.get("config"), self.config)
            raise InputError(
                f"--checkpoint {path}: does not fit agent {self.name!r}{hint}: {error}"
            ) from None


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _configuration_hint(saved: Any, config: AgentConfig) -> str:
    """Where a checkpoint was trained with other settings (an ablation's, say), the ``--set`` options
    that rebuild its network: the top-level fields whose saved value differs from ``config``'s."""
    from navsim_lite.registry import config_to_dict

    if not isinstance(saved, Mapping):
        return ""
    current = config_to_dict(config)
    options = [
        f"--set {key}={str(value).lower() if isinstance(value, bool) else value}"
        for key, value in saved.items()
        if key in current and current[key] != value and not isinstance(value, (Mapping, list))
    ]
    return f" (it was trained with {' '.join(options)})" if options else ""


def _merge(parts) -> dict[str, np.ndarray]:
    merged: dict[str, np.ndarray] = {}
    for part in parts:
        clash = set(part) & set(merged)
        if clash:
            raise ValueError(f"two builders emit the same key {sorted(clash)[0]!r}")
        merged.update(part)
    return merged


def collate_arrays(samples: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stack per-sample arrays into batched float32 arrays (batch axis first)."""
    if not samples:
        return {}
    return {key: np.stack([s[key] for s in samples]).astype(np.float32) for key in samples[0]}


def collate(samples: Sequence[Mapping[str, np.ndarray]]) -> dict[str, torch.Tensor]:
    """Stack per-sample arrays into batched float32 tensors (batch axis first)."""
    import torch

    return {key: torch.from_numpy(array) for key, array in collate_arrays(samples).items()}


def _float64(values) -> np.ndarray:
    """A torch tensor or a numpy array as float64 numpy (ONNX Runtime returns numpy)."""
    if hasattr(values, "detach"):
        values = values.detach().cpu().double().numpy()
    return np.asarray(values, dtype=np.float64)


def predictions_to_trajectories(predictions: Mapping[str, Any], interval_s: float) -> list[Trajectory]:
    """`PLAN_OUTPUTS` (torch tensors or numpy arrays) as one `Trajectory` per batch row."""
    poses = _float64(predictions["trajectory"])
    modes = predictions.get("trajectories")
    scores = predictions.get("scores")
    if modes is None:
        return [Trajectory(p, interval_s) for p in poses]
    modes, scores = _float64(modes), _float64(scores)
    return [Trajectory(p, interval_s, m, s) for p, m, s in zip(poses, modes, scores, strict=True)]


__all__ = [
    "PLAN_OUTPUTS",
    "Agent",
    "AgentConfig",
    "FeatureBuilder",
    "SensorConfig",
    "TargetBuilder",
    "Trajectory",
    "TrajectorySampling",
    "collate",
    "collate_arrays",
    "numpy_generator",
    "predictions_to_trajectories",
    "token_seed",
    "torch_generator",
]
