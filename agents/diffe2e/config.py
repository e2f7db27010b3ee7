"""Configuration of the tiny DiffE2E (agents.md §5, §8.5; Zhao et al., arXiv 2505.19516).

DiffE2E has no public code, so most of the planning head is not fixed by its authors. Each field says
where its value comes from: "paper" (the DiffE2E text), "agents.md" (the assumption of our spec, §8.5) or
"ours" (a choice of this reimplementation). The perception trunk, its auxiliary loss weights (10 / 1 / 10)
and the training protocol are the shared ones, so only the planning head and the stage split differ from
TransFuser's. The fields marked "ablation switch" reproduce the paper's ablations (its CARLA ablation table
and its navtest denoising-steps figure).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from navsim_lite.agents.perception.config import LearnedAgentConfig, PerceptionConfig, TimestepSpacing

DecoderMode = Literal["hybrid", "full_diffusion", "full_supervision"]
PredictionType = Literal["sample", "epsilon"]
TrainingStages = Literal["two_stage", "two_stage_joint", "one_stage"]
ReconstructionNorm = Literal["l1", "l2"]


def _perception_with_image_tokens() -> PerceptionConfig:
    # the condition reads the final 2×8 image grid (paper §3.1: "image feature grids")
    return PerceptionConfig(image_tokens=True)


@dataclass
class DiffE2EConfig(LearnedAgentConfig):
    perception: PerceptionConfig = field(default_factory=_perception_with_image_tokens)
    num_poses: int = 8  # paper: prediction horizon 8 on NAVSIM (4 s at 0.5 s)

    # --- decoder (paper §3.2: self-attention over [waypoint tokens, explicit queries], then cross-
    # attention to the condition; depth, width, heads, FFN and norm placement are not given) ------------
    # Ablation switch (paper's ablation table, "Training paradigm"): "hybrid" = 8 waypoint tokens + 2
    # explicit query tokens (speed class, speed value); "full_diffusion" = the 8 waypoint tokens only, no
    # explicit heads; "full_supervision" ("full discrimination") = no diffusion: the 8 waypoint tokens are
    # learned queries, the trajectory is regressed, the explicit heads stay.
    decoder_mode: DecoderMode = "hybrid"
    decoder_layers: int = 3  # agents.md (3-6 suggested); pre-norm nn.TransformerDecoderLayer (ours)
    decoder_heads: int = 4  # agents.md
    decoder_ffn: int = 256  # agents.md; d = perception.d_model (128)
    timestep_mlp_ratio: int = 4  # ours: sinusoidal(t) -> Linear(d, 4d) -> SiLU -> Linear(4d, d)
    # Ablation switch (paper's ablation table, "w/o GRU"): True = autoregressive GRUCell read-out over the
    # waypoint tokens (agents.md §5.3 assumption: hidden state = mean of the waypoint tokens, step input =
    # k-th token and the previous waypoint, output = the increment to the next waypoint; ours: starts at
    # the ego origin, works in normalised coordinates); False = a Linear per token.
    gru_readout: bool = True

    # --- diffusion (paper App. B: square cosine schedule, 100 forward steps, 2 reverse DDIM steps) -------
    num_train_timesteps: int = 100  # paper
    max_beta: float = 0.999  # diffusers' squaredcos_cap_v2 cap; the paper's "0.0001, 0.02" are inert there
    # Ablation switch (paper's ablation table, "Output", and App. RQ1): "sample" = the decoder predicts the
    # clean trajectory x0 (the paper's choice); "epsilon" = it predicts the noise (the loss is on the noise).
    prediction_type: PredictionType = "sample"
    # Ablation switch (paper's denoising-steps figure on navtest: 1 step worst, 2 best, more slowly worse;
    # try 1, 2, 3, 5, 10). Steps are DDIM (η = 0).
    num_inference_steps: int = 2
    # Ablation switch (agents.md §5.5 note b; the paper does not say): "trailing" visits 99, 49 for 2 steps,
    # so the pure-noise start is labelled with the noise level it has; "leading" (diffusers' default)
    # visits 50, 0.
    timestep_spacing: TimestepSpacing = "trailing"
    # ours (Diffusion Policy's DDPMScheduler default clip_sample=True): clip the x0 estimate of each DDIM
    # step to the normalised range [-1, 1]; None = no clipping
    clip_sample: float | None = 1.0
    # ours (paper: not stated): samples drawn per token. K > 1 adds `trajectories (B, K, 8, 3)` and uniform
    # `scores` 1/K (DiffE2E has no scorer); the driven plan is always the first sample.
    num_samples: int = 1

    # --- explicit heads (paper §3.3: speed into brake / walking / slow / fast with class-weighted CE;
    # the revised title adds regression; thresholds and the regression target are agents.md §8.5) ------
    # GT speed at +2 s (central difference of the poses at 1.5 s and 2.5 s): brake below the first value,
    # walking below the second, low below the third, high from it on (m/s)
    speed_class_thresholds: tuple[float, float, float] = (0.5, 2.0, 8.0)
    speed_class_smoothing: float = 1.0  # ours: count added to every class before inverse-frequency weights

    # --- losses (paper, NAVSIM: diffusion weight 10; agents.md: speed CE 1, speed L1 1) ----------------
    trajectory_weight: float = 10.0  # paper
    # agents.md §8.5: L1 on the normalised (x, y, heading); "l2" = the paper's formula (squared L2)
    reconstruction_norm: ReconstructionNorm = "l1"
    speed_class_weight: float = 1.0  # agents.md
    speed_regression_weight: float = 1.0  # agents.md: L1 on the mean GT speed over the 4 s (m/s)

    # --- training (paper §4.1: stage 1 perception with its losses, stage 2 the decoder with perception
    # frozen; App. A.1 says stage 2 trains both; NAVSIM is not stated). Ablation switch: "two_stage" =
    # first half of the epochs perception only, second half the decoder only with the trunk frozen;
    # "two_stage_joint" = the second half trains both (App. A.1's reading); "one_stage" = both all along.
    training_stages: TrainingStages = "two_stage"
