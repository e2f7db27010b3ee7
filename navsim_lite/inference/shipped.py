"""`ShippedModelAgent`: an agent whose torch network ships trained, as ``checkpoint.pt`` and exported as
``model.onnx`` beside the module that defines it (the ego-status MLP, TransFuser, DiffusionDrive,
DiffE2E; a plugin agent can ship the same two files).

Evaluating the shipped weights runs ``model.onnx`` on ONNX Runtime, so the default install (no torch)
evaluates every shipped agent; the torch network is built only when something needs it: training, a
``--checkpoint``, a configuration other than the exported one, or ``--set runtime=torch``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from navsim_lite.agent import Agent, AgentConfig, Trajectory, collate_arrays, predictions_to_trajectories
from navsim_lite.errors import InputError
from navsim_lite.inference.onnx_runtime import OnnxPlanner, network_config
from navsim_lite.registry import config_to_dict
from navsim_lite.scene import AgentInput, Scene

if TYPE_CHECKING:  # pragma: no cover
    from torch import nn

SHIPPED_CHECKPOINT_FILE = "checkpoint.pt"
SHIPPED_ONNX_FILE = "model.onnx"
Runtime = Literal["auto", "onnx", "torch"]
RUNTIMES = ("auto", "onnx", "torch")


@dataclass
class ShippedModelConfig(AgentConfig):
    # load the weights shipped beside the agent's module when no --checkpoint is given
    use_shipped_checkpoint: bool = True
    # auto: the shipped weights run as model.onnx on ONNX Runtime when the configuration is the exported
    # one, else the torch network; onnx / torch: only that one
    runtime: Runtime = "auto"


class ShippedModelAgent(Agent):
    """Base of agents with a torch network (`build_model`) and shipped trained weights. ``model`` is built
    on first use; `initialize` picks the runtime (`ShippedModelConfig.runtime`)."""

    config_class = ShippedModelConfig
    config: ShippedModelConfig

    def __init__(self, config: ShippedModelConfig | None = None):
        self._model: nn.Module | None = None
        self.onnx: OnnxPlanner | None = None
        super().__init__(config)
        self.weights: Path | None = None  # the file `initialize` loaded (model.onnx or a torch checkpoint)
        if self.config.runtime not in RUNTIMES:
            raise InputError(f"--set runtime={self.config.runtime}: expected one of {', '.join(RUNTIMES)}")

    def build_model(self) -> nn.Module:
        raise NotImplementedError(f"agent {self.name!r} must build its model")

    @property
    def model(self) -> nn.Module:
        """The torch network, built on first use (so that running the shipped ONNX model imports no torch).
        Refused once `initialize` chose the ONNX export: the network would hold no trained weights."""
        if self.onnx is not None:
            raise InputError(
                f"agent {self.name!r} runs its ONNX export ({self.onnx.path}); its torch network was not "
                "loaded (--set runtime=torch loads it)"
            )
        if self._model is None:
            try:
                self._model = self.build_model()
            except ModuleNotFoundError as error:
                if error.name != "torch":
                    raise
                raise InputError(
                    f"agent {self.name!r}: its torch network needs torch (pip install 'navsim-lite[learning]'); "
                    "without it the shipped weights run on ONNX Runtime, with the exported configuration"
                ) from None
        return self._model

    @model.setter
    def model(self, model: nn.Module | None) -> None:
        self._model = model

    @property
    def trainable(self) -> bool:
        return True

    # --- shipped files --------------------------------------------------------------------------------
    @classmethod
    def shipped_file(cls, name: str) -> Path:
        return Path(sys.modules[cls.__module__].__file__).with_name(name)

    @classmethod
    def shipped_checkpoint(cls) -> Path:
        """``checkpoint.pt`` beside the module that defines the agent class."""
        return cls.shipped_file(SHIPPED_CHECKPOINT_FILE)

    @classmethod
    def shipped_onnx(cls) -> Path:
        """``model.onnx`` beside the module that defines the agent class (`navsim-lite export` writes it)."""
        return cls.shipped_file(SHIPPED_ONNX_FILE)

    # --- evaluation -----------------------------------------------------------------------------------
    def initialize(self, checkpoint: Path | None = None) -> None:
        """Load ``checkpoint`` into the torch network, else the shipped weights: ``model.onnx`` where the
        runtime allows it, else ``checkpoint.pt``. Without any weights, refuse: an untrained network's plans
        would be scored as if they were the agent's; ``use_shipped_checkpoint=false`` asks for exactly that
        (random initialisation), for sanity checks."""
        runtime = self.config.runtime
        shipped = checkpoint is None and self.config.use_shipped_checkpoint
        if runtime == "onnx" and not shipped:
            raise InputError(
                f"agent {self.name!r}: runtime=onnx runs the shipped model.onnx only; a --checkpoint or "
                "use_shipped_checkpoint=false runs on torch (runtime=auto or torch)"
            )
        if shipped and runtime != "torch":
            problem = self._load_onnx()
            if problem is None:
                self.weights = self.shipped_onnx()
                return
            if runtime == "onnx":
                raise InputError(problem)
        if shipped:
            checkpoint = self.shipped_checkpoint()
            if not checkpoint.is_file():
                raise InputError(
                    f"agent {self.name!r}: no trained weights ({checkpoint} is missing); train one with "
                    f"`navsim-lite train --agent {self.name}` and pass --checkpoint, or --set "
                    "use_shipped_checkpoint=false to evaluate the untrained network"
                )
        super().initialize(checkpoint)
        self.weights = None if checkpoint is None else Path(checkpoint)

    @property
    def runtime_in_use(self) -> str:
        """``onnx`` or ``torch``: what `initialize` chose (for summary.json)."""
        return "onnx" if self.onnx is not None else "torch"

    def _load_onnx(self) -> str | None:
        """Load the shipped ONNX model; the reason it cannot serve this agent, or None once loaded."""
        path = self.shipped_onnx()
        if not path.is_file():
            return (
                f"agent {self.name!r}: no exported model ({path} is missing; `navsim-lite export` writes it)"
            )
        planner = OnnxPlanner(path)
        if planner.agent != self.name:
            return f"{path}: agent: exported from agent {planner.agent!r}, not {self.name!r}"
        exported, wanted = network_config(planner.config), network_config(config_to_dict(self.config))
        if exported != wanted:
            changed = sorted(k for k in wanted.keys() | exported.keys() if wanted.get(k) != exported.get(k))
            return (
                f"{path}: exported with another configuration ({', '.join(changed)} differ); "
                "runtime=torch runs this one"
            )
        self.onnx = planner
        return None

    def compute_trajectory(
        self,
        agent_inputs: Sequence[AgentInput],
        scenes: Sequence[Scene] | None = None,
        seeds: Sequence[int] | None = None,
    ) -> list[Trajectory]:
        if self.onnx is None:
            return super().compute_trajectory(agent_inputs, scenes, seeds)
        seeds = seeds if seeds is not None else [0] * len(agent_inputs)
        features = collate_arrays([self.compute_features(x) for x in agent_inputs])
        predictions = self.onnx.predictions(features, seeds)
        return predictions_to_trajectories(predictions, self.trajectory_sampling.interval_s)

    # --- export ---------------------------------------------------------------------------------------
    def plan(self, features, noise):
        """The torch network's plan outputs (`navsim_lite.agent.PLAN_OUTPUTS`) from batched features and the
        start noise ``(B, *shape)`` (None for a deterministic network): the graph `navsim-lite export`
        writes to ONNX."""
        return self.model.plan(features, noise)

    @property
    def start_noise_draws(self) -> tuple[int, tuple[int, ...]] | None:
        """How the torch network draws a token's start noise from its generator: ``count`` successive
        ``torch.randn(shape)`` calls, stacked; None when it draws none."""
        return getattr(self.model, "start_noise_draws", None)


__all__ = ["SHIPPED_CHECKPOINT_FILE", "SHIPPED_ONNX_FILE", "ShippedModelAgent", "ShippedModelConfig"]
