"""Configuration of the tiny DiffusionDrive (agents.md §4, §8.4).

Each field's comment gives DiffusionDrive's value (hustvl/DiffusionDrive ``transfuser_config.py`` and
``transfuser_model_v2.py``); where ours differs it is the small-scale choice. The perception trunk, its
auxiliary loss weights (10 / 1 / 10) and the training protocol are the shared ones, so that only the
planning head differs from TransFuser's.
"""

from __future__ import annotations

from dataclasses import dataclass

from navsim_lite.agents.perception.config import LearnedAgentConfig


@dataclass
class DiffusionDriveConfig(LearnedAgentConfig):
    # --- anchors and normalisation (fitted on the train split by `fit_data_statistics`) ---------------
    num_anchors: int = 20  # DiffusionDrive 20 (its N_infer ablation: 10 / 20 / 40); ablation switch
    num_poses: int = 8  # 4 s at 0.5 s
    kmeans_restarts: int = 10  # k-means++ restarts, the lowest inertia wins
    kmeans_iterations: int = 300  # Lloyd iterations per restart (stops earlier once assignments settle)
    kmeans_seed: int = 0

    # --- schedule (diffusers DDIMScheduler defaults with "scaled_linear" and "sample" prediction) ------
    num_train_timesteps: int = 1000
    beta_start: float = 1e-4
    beta_end: float = 0.02
    train_timestep_limit: int = 50  # training draws t uniformly from [0, 50): the truncation
    anchor_noise_timestep: int = 8  # inference noises the normalised anchors at t = 8
    # Denoising steps at inference; the original runs 2, evaluated at t = 10 and 0. Ablation switch
    # (1 / 2 / 3 / 5): timesteps are round(i · span / steps), i = steps-1 … 0 (schedule.inference_timesteps).
    num_inference_steps: int = 2
    inference_timestep_span: int = 20  # the 20 in DiffusionDrive's step_ratio = 20 / step_num

    # --- cascade decoder (DiffusionDrive: d 256, 8 heads, FFN 1024, 2 layers, dropout 0.1) -----------
    num_cascade_layers: int = 2  # DiffusionDrive 2 (its ablation: 1 / 2 / 4)
    num_heads: int = 4  # ours: head width 32 as in the original's 256 / 8
    ffn_dim: int = 512  # ours: ×4 of d_model as the original
    sine_dim_per_coordinate: int = 16  # original 32 (64 per waypoint); agents.md §8.4
    time_embedding_ratio: int = 4  # time MLP hidden width = ratio · d_model, as the original
    bev_grid_sampling: bool = True  # ablation switch: False drops the waypoint-sampled BEV attention
    dropout: float = 0.0  # original 0.1; ours 0 like the shared trunk, so training depends on the seeds only
    score_prior: float = 0.01  # score bias initialised to logit(0.01), as the original

    # --- loss (DiffusionDrive: 12 · Σ_layers(10 · focal + 8 · L1)) -----------------------------------
    trajectory_weight: float = 12.0
    score_weight: float = 10.0
    regression_weight: float = 8.0
    focal_gamma: float = 2.0
    focal_alpha: float = 0.25
