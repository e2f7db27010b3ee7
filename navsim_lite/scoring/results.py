"""What scoring returns: `ScoreResult` (per-proposal columns, simulated states, explanations) and the
result column names of NAVSIM's CSV for v1 (PDMS) and v2 (EPDMS)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navsim_lite.metrics.base import Explanation
from navsim_lite.metrics.epdms import COLUMNS as EPDMS_COLUMNS

__all__ = ["V1_COLUMNS", "V2_COLUMNS", "Explanation", "ScoreResult"]

V1_COLUMNS = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "ego_progress",
    "time_to_collision_within_bound",
    "comfort",
    "driving_direction_compliance",
    "score",
)
V2_COLUMNS = (*EPDMS_COLUMNS, "score")


@dataclass(eq=False)
class ScoreResult:
    """Per-proposal scores ``(P,)``, simulated states ``(P, 41, 11)`` and explanations."""

    version: str
    no_at_fault_collisions: np.ndarray
    drivable_area_compliance: np.ndarray
    driving_direction_compliance: np.ndarray
    time_to_collision_within_bound: np.ndarray
    ego_progress: np.ndarray
    comfort: np.ndarray
    score: np.ndarray
    progress_raw_m: np.ndarray
    simulated_states: np.ndarray
    explanations: list[list[Explanation]]
    valid: np.ndarray
    reason: list[str | None]
    comfort_checks: np.ndarray  # (P, 6) booleans, order metrics.comfort.COMFORT_CHECKS
    ego_areas: np.ndarray  # (P, 41, 3) multiple lanes, non-drivable area, oncoming traffic
    time_to_at_fault_collision_s: np.ndarray  # (P,) inf where none
    time_to_ttc_infraction_s: np.ndarray
    traffic_light_compliance: np.ndarray | None = None
    lane_keeping: np.ndarray | None = None
    history_comfort: np.ndarray | None = None
    extended_comfort: np.ndarray | None = None
    epdms: np.ndarray | None = None
    # with explanations only: the exact smallest distance between the ego box and an object's box over the
    # horizon, when, and to which object ("TYPE token"); NaN / None on invalid rows and without objects
    clearance_m: np.ndarray | None = None
    clearance_s: np.ndarray | None = None
    clearance_object: list[str | None] | None = None
    reference: ScoreResult | None = field(default=None, repr=False)
    # columns ``(P,)`` of metrics beyond NAVSIM's, by name, in evaluation order (a metric module added to
    # a score formula's list lands here)
    other_metrics: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.score)

    @property
    def columns(self) -> tuple[str, ...]:
        """NAVSIM's result columns of this version, any other metrics' columns before ``score``."""
        named = V2_COLUMNS if self.version == "v2" else V1_COLUMNS
        return (*named[:-1], *self.other_metrics, named[-1])

    def closest_approach(self, i: int) -> str | None:
        """ "closest approach 0.42 m to VEHICLE obj3 at 2.3 s" for proposal ``i`` (None without explanations
        or objects)."""
        if self.clearance_object is None or self.clearance_object[i] is None:
            return None
        return (
            f"closest approach {self.clearance_m[i]:.2f} m to {self.clearance_object[i]} at "
            f"{float(self.clearance_s[i]):g} s"
        )

    def column(self, name: str) -> np.ndarray:
        """The ``(P,)`` values of result column ``name``."""
        return self.other_metrics[name] if name in self.other_metrics else getattr(self, name)

    def rows(self) -> list[dict]:
        """One dict per proposal with NAVSIM's result column names (plus ``valid`` and ``reason``)."""
        rows = []
        for i in range(len(self)):
            row = {name: float(self.column(name)[i]) for name in self.columns}
            row["valid"] = bool(self.valid[i])
            if self.reason[i]:
                row["reason"] = self.reason[i]
            rows.append(row)
        return rows

    def _per_row_fields(self) -> list[str]:
        """Names of the fields with one entry per proposal (arrays ``(P, ...)`` and lists)."""
        num = len(self.score)
        return [
            name
            for name, value in self.__dict__.items()
            if (type(value) is np.ndarray and value.ndim and len(value) == num) or type(value) is list
        ]

    def select(self, indices, per_row_fields: list[str] | None = None) -> ScoreResult:
        """The proposals ``indices`` as a result of their own: an index array copies them, a slice gives
        views. ``per_row_fields``: `_per_row_fields` when the caller has it already."""
        rows = indices if isinstance(indices, slice) else np.asarray(indices)
        values = dict(self.__dict__)
        for name in self._per_row_fields() if per_row_fields is None else per_row_fields:
            value = values[name]
            if type(value) is np.ndarray or isinstance(rows, slice):
                values[name] = value[rows]
            else:
                values[name] = [value[i] for i in rows]
        values["other_metrics"] = {name: value[rows] for name, value in self.other_metrics.items()}
        # every field is set from this result's: fill the instance directly (the dataclass __init__ with
        # its ~30 arguments is most of a small selection's cost)
        selected = object.__new__(ScoreResult)
        selected.__dict__.update(values)
        return selected

    def split(self, bounds) -> list[ScoreResult]:
        """The consecutive proposals ``bounds[i]:bounds[i + 1]`` as results of their own (views of this
        result's arrays: splitting a batch copies nothing)."""
        fields = self._per_row_fields()
        return [
            self.select(slice(start, end), fields) for start, end in zip(bounds[:-1], bounds[1:], strict=True)
        ]
