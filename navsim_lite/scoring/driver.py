"""The scoring driver (pdm-score.md §3): plans to reference poses, simulation, then the metrics of the
score formula in order, and the result.

`score_plans` scores agent plans the way NAVSIM scores its agent output: each plan with the PDM-Closed
reference as row 0 ("candidate" semantics, EP normalised against the reference only), while simulating and
checking all plans in one vectorised pass; ``semantics="batch"`` normalises EP over all proposals, which is
what PDM-Closed does with its own proposals (`score_states`). `score_scenes` does the same for many scenes
in one pass.

Where the work is: per scene, `scene_pack` (cached on the scene; a batch of scenes packs their objects in one
unpadded pass, `ScenePack.build`); per batch of proposals, the simulation
and the shared ego geometry of `ProposalRows` (each computed once, on first use); then each metric.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.metrics import epdms, pdms
from navsim_lite.metrics.base import Explanation, MetricOutput
from navsim_lite.scene.vehicle import PACIFICA, VehicleParameters
from navsim_lite.scoring.pack import ScenePack, scene_pack
from navsim_lite.scoring.results import ScoreResult
from navsim_lite.scoring.rows import ProposalRows
from navsim_lite.scoring.scoring_scene import ScoringScene
from navsim_lite.simulation import (
    NUM_REFERENCE_POSES,
    REFERENCE_INTERVAL_S,
    global_poses_to_reference,
    initial_state_array,
    plan_to_reference,
    simulate,
    validate_plans,
)
from navsim_lite.simulation.state import NUM_STATES

FORMULAS = {"v1": pdms, "v2": epdms}  # score version -> formula module (METRICS, MULTIPLIERS, aggregate)


def score_states(
    scene: ScoringScene,
    states,
    profile="navsim-v1.1",
    semantics: str = "batch",
    version: str = "v1",
    reference_index: int = 0,
    valid: np.ndarray | None = None,
    reasons: list[str | None] | None = None,
    previous_states: np.ndarray | None = None,
    human: dict[str, float] | None = None,
    vehicle: VehicleParameters | None = None,
    explain: bool = True,
) -> ScoreResult:
    """Score simulated states ``(P, 41, 11)`` in ``scene``.

    ``semantics``: "batch" normalises EP by the best masked progress of all proposals; "candidate" by
    the larger of each proposal's and row ``reference_index``'s. ``version``: "v1" (PDMS) or "v2" (EPDMS;
    ``previous_states`` give EC, ``human`` the human-filter row). Rows with ``valid`` False score 0.
    ``explain=False`` skips the per-row explanations (vocabulary scoring of thousands of plans).
    ``vehicle``: the ego box scored (default: the scene's, `ScoringScene.vehicle`)."""
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 3:
        raise InputError(f"states: expected shape (P, T, {NUM_STATES}), got {states.shape}")
    rows = np.zeros(len(states), dtype=np.int64)
    return score_rows(
        scene_pack(scene), states, rows, np.array([reference_index]), semantics, version, valid, reasons,
        previous_states, human, scene.vehicle if vehicle is None else vehicle, explain,
    )  # fmt: skip


def score_rows(
    pack: ScenePack,
    states: np.ndarray,
    row_scene: np.ndarray,
    reference_rows: np.ndarray,
    semantics: str,
    version: str,
    valid,
    reasons,
    previous_states,
    human,
    vehicle: VehicleParameters,
    explain: bool = True,
) -> ScoreResult:
    """Score simulated states ``(R, T, 11)``, row ``r`` in scene ``row_scene[r]`` of ``pack``: each metric
    of the version's formula in order, invalid rows zeroed, then the aggregate."""
    if version not in FORMULAS:
        raise InputError(f"version must be 'v1' or 'v2', got {version!r}")
    if semantics not in ("batch", "candidate"):
        raise InputError(f"semantics must be 'batch' or 'candidate', got {semantics!r}")
    if states.ndim != 3 or states.shape[-1] != NUM_STATES or states.shape[1] < 2:
        raise InputError(f"states: expected shape (P, T, {NUM_STATES}), got {states.shape}")
    num, steps = states.shape[:2]
    valid = np.ones(num, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    reasons = [None] * num if reasons is None else list(reasons)
    finite = np.isfinite(states).all(axis=(1, 2))
    if not finite.all():
        for i in np.flatnonzero(~finite & valid):
            reasons[i] = f"proposal {i}: simulated states are not finite"
    valid = valid & finite
    all_valid = bool(valid.all())
    if not all_valid:  # invalid rows keep their (finite) first state, so every array stays finite
        states = np.where(valid[:, None, None], states, np.nan_to_num(states[:, :1]))
    if pack.num_frames < steps:
        raise InputError(f"{pack.num_frames} observation frames, need at least {steps}")

    formula = FORMULAS[version]
    rows = ProposalRows(
        pack, states, row_scene, reference_rows, valid, version, semantics, tuple(formula.MULTIPLIERS), vehicle,
        previous_states, explain, REFERENCE_INTERVAL_S,
    )  # fmt: skip
    zero = np.where(valid, 1.0, 0.0)
    terms: dict[str, MetricOutput] = {}
    details: dict[str, Any] = {"ego_areas": rows.ego_areas}
    for metric in formula.METRICS:
        output = metric.evaluate(rows, terms)
        values = output.values
        # invalid rows score 0 (with every row valid, float values stay as they are: v * 1.0 is v)
        if not (all_valid and values.dtype == np.float64):
            output.values = np.where(np.isnan(values), values, values * zero)
        terms[metric.NAME] = output
        details.update(output.details)
    columns, score = formula.aggregate({name: term.values for name, term in terms.items()}, human)
    explanations: list[list[Explanation]] = [[] for _ in range(num)]
    for name, term in terms.items():
        if columns[name] is not term.values:
            continue  # the human filter set this term to 1: nothing left to explain
        for row, explanation in term.explanations:
            explanations[row].append(explanation)
    for i in () if all_valid else np.flatnonzero(~valid):
        explanations[i] = [Explanation("valid", None, None, reasons[i] or "invalid proposal")]
    if explain:
        details.update(_closest_approach(rows))
    named = {name: columns.pop(name) for name in list(columns) if name in ScoreResult.__dataclass_fields__}
    if version == "v2":
        named["epdms"] = score * zero
    return ScoreResult(
        version=version,
        score=score * zero,
        simulated_states=states,
        explanations=explanations,
        valid=valid,
        reason=reasons,
        other_metrics=columns,
        **named,
        **details,
    )


def _closest_approach(rows: ProposalRows) -> dict[str, Any]:
    """``clearance_m`` and ``clearance_s`` ``(R,)`` (NaN on invalid rows and where there is no object) and
    ``clearance_object``, "TYPE token" per row (None there)."""
    distance, step, nearest = rows.closest_approach()
    found = (nearest >= 0) & rows.valid
    names: dict[tuple[int, int], str] = {}  # once per object: a vocabulary's rows share a few
    for r in np.flatnonzero(found):
        key = (int(rows.row_scene[r]), int(nearest[r]))
        if key not in names:
            token, type_name = rows.describe(r, key[1])
            names[key] = f"{type_name} {token}"
    scenes, objects = rows.row_scene.tolist(), nearest.tolist()
    return {
        "clearance_m": np.where(found, distance, np.nan),
        "clearance_s": np.where(found, np.round(step * rows.interval_s, 10), np.nan),
        "clearance_object": [
            names[scenes[r], objects[r]] if ok else None for r, ok in enumerate(found.tolist())
        ],
    }


def scene_initial_state(scene: ScoringScene) -> np.ndarray:
    return initial_state_array(scene.ego_rear_axle, scene.ego_velocity, scene.ego_acceleration)


def score_plans(
    scene: ScoringScene,
    agent_plans_local,
    interval_s: float = 0.5,
    reference_poses_global=None,
    profile="navsim-v1.1",
    version: str = "v1",
    semantics: str = "candidate",
    reference_interval_s: float = REFERENCE_INTERVAL_S,
    previous_states: np.ndarray | None = None,
    human: dict[str, float] | None = None,
    explain: bool = True,
) -> ScoreResult:
    """Score agent plans ``(P, N, 3)`` (ego rear-axle frame, poses at t0 + k*interval_s) in ``scene``.

    ``reference_poses_global (M, 3)``: the PDM-Closed trajectory at ``reference_interval_s`` from t0, the EP
    normaliser. Default "candidate" semantics scores each plan as NAVSIM scores its agent output (plan +
    reference); "batch" normalises EP over all plans and the reference. Plans with NaN/inf poses score 0
    with a reason; the others are unaffected. The result has the P agent rows; ``result.reference`` holds
    the reference's own row. ``explain=False`` skips the explanations (faster for large vocabularies)."""
    plans, valid, reasons = validate_plans(agent_plans_local, "plan")
    safe_plans = plans if valid.all() else np.where(valid[:, None, None], plans, 0.0)
    references = plan_to_reference(scene.ego_rear_axle, safe_plans, interval_s, scene.timestamp_us, profile)
    if reference_poses_global is None and semantics == "candidate":
        raise InputError("candidate semantics normalise EP against a reference: pass reference_poses_global")
    offset = 0
    if reference_poses_global is None:
        states = simulate(scene_initial_state(scene), references, profile)
    else:
        states = _with_reference_states(
            scene, references, reference_poses_global, reference_interval_s, profile
        )
        valid = np.concatenate([[True], valid])
        reasons = [None, *reasons]
        offset = 1
    result = score_states(
        scene,
        states,
        profile,
        semantics,
        version,
        0,
        valid,
        reasons,
        previous_states=previous_states,
        human=human,
        explain=explain,
    )
    if offset == 0:
        return result
    reference, agents = result.split([0, 1, len(result)])
    agents.reference = reference
    return agents


def _with_reference_states(
    scene: ScoringScene, references: np.ndarray, poses_global, interval_s: float, profile
) -> np.ndarray:
    """``(1 + P, 41, 11)``: the simulated states of the scene's PDM-Closed trajectory ``poses_global``
    (global poses at ``interval_s``), then those of the plans' reference poses ``references (P, 41, 3)``.
    The trajectory's are kept on the scene for the last trajectory given: like its pack they depend on the
    scene only, so a scene scored again with its reference converts and simulates only the plans. Each row
    is simulated on its own (`simulate`), so a row's bits are the same alone or with others."""
    poses = np.asarray(poses_global, dtype=np.float64)
    key = (poses.shape, poses.tobytes(), interval_s, profile)
    cached = getattr(scene, "_scoring_reference", None)
    if cached is not None and cached[0] == key:
        return np.concatenate([cached[1], simulate(scene_initial_state(scene), references, profile)])
    reference = global_poses_to_reference(poses[None], interval_s, scene.timestamp_us, profile)
    states = simulate(scene_initial_state(scene), np.concatenate([reference, references]), profile)
    scene._scoring_reference = (key, states[:1].copy())
    return states


def _common_vehicle(scenes: list[ScoringScene]) -> VehicleParameters:
    """The one ego box of a batch of scenes (the batch scores every row with one box)."""
    vehicles = {scene.vehicle for scene in scenes}
    if len(vehicles) > 1:
        raise InputError("score_scenes: the scenes score different ego boxes; score them in separate calls")
    return vehicles.pop() if vehicles else PACIFICA


def score_scenes(
    scenes: list[ScoringScene],
    agent_plans_local: list,
    reference_poses_global: list,
    interval_s: float = 0.5,
    profile="navsim-v1.1",
    version: str = "v1",
    semantics: str = "candidate",
    reference_interval_s: float = REFERENCE_INTERVAL_S,
    explain: bool = True,
) -> list[ScoreResult]:
    """`score_plans` for many scenes at once: all plans of all scenes are simulated in one batch and
    checked in one vectorised pass (each against its own scene). ``agent_plans_local[i]`` is ``(P_i, N, 3)``
    and ``reference_poses_global[i]`` the PDM-Closed trajectory of ``scenes[i]``; returns one result per
    scene, equal to what `score_plans` gives for it alone."""
    if not (len(scenes) == len(agent_plans_local) == len(reference_poses_global)):
        raise InputError("score_scenes: scenes, plans and reference trajectories must have the same length")
    plan_sets, valid, reasons, row_scene, reference_rows = [], [], [], [], []
    for s, (scene, plans) in enumerate(zip(scenes, agent_plans_local, strict=True)):
        plans, plan_valid, plan_reasons = validate_plans(plans, f"scene {scene.name}: plan")
        plan_sets.append(plans if plan_valid.all() else np.where(plan_valid[:, None, None], plans, 0.0))
        reference_rows.append(len(row_scene))
        valid.extend([True, *plan_valid])
        reasons.extend([None, *plan_reasons])
        row_scene.extend([s] * (1 + len(plans)))
    row_scene = np.array(row_scene, dtype=np.int64)
    reference_rows = np.array(reference_rows)
    is_agent_row = np.ones(len(row_scene), dtype=bool)
    is_agent_row[reference_rows] = False
    rear_axles = np.stack([scene.ego_rear_axle for scene in scenes])
    origins = rear_axles[row_scene]
    stamps = np.array([scene.timestamp_us for scene in scenes], dtype=np.int64)[row_scene]
    references = np.empty((len(row_scene), NUM_REFERENCE_POSES, 3))
    if len({p.shape[1:] for p in plan_sets}) == 1 and len({np.shape(r) for r in reference_poses_global}) == 1:
        # one conversion call for all rows (per-row origins and timestamps)
        agent_rows = np.flatnonzero(is_agent_row)
        references[agent_rows] = plan_to_reference(
            origins[agent_rows], np.concatenate(plan_sets), interval_s, stamps[agent_rows], profile
        )
        references[reference_rows] = global_poses_to_reference(
            np.stack([np.asarray(r, dtype=np.float64) for r in reference_poses_global]),
            reference_interval_s, stamps[reference_rows], profile,
        )  # fmt: skip
    else:
        for s, (scene, plans, reference) in enumerate(
            zip(scenes, plan_sets, reference_poses_global, strict=True)
        ):
            start = reference_rows[s]
            references[start] = global_poses_to_reference(
                np.asarray(reference, dtype=np.float64)[None],
                reference_interval_s,
                scene.timestamp_us,
                profile,
            )[0]
            references[start + 1 : start + 1 + len(plans)] = plan_to_reference(
                scene.ego_rear_axle, plans, interval_s, scene.timestamp_us, profile
            )
    initial = initial_state_array(
        rear_axles,
        np.stack([scene.ego_velocity for scene in scenes]),
        np.stack([scene.ego_acceleration for scene in scenes]),
    )[row_scene]
    states = simulate(initial, references, profile)
    pack = ScenePack.build(scenes)
    result = score_rows(
        pack, states, row_scene, np.array(reference_rows), semantics, version, np.array(valid), reasons, None,
        None, _common_vehicle(scenes), explain,
    )  # fmt: skip
    # each scene's rows: its reference, then its agents
    blocks = result.split(
        [*(row for start in reference_rows.tolist() for row in (start, start + 1)), len(row_scene)]
    )
    for reference, agents in zip(blocks[0::2], blocks[1::2], strict=True):
        agents.reference = reference
    return blocks[1::2]
