"""Comfort (v1 C, weight 2) and the signals v2's history comfort and extended comfort reuse
(pdm-score.md §3.7). Savitzky-Golay derivatives as nuPlan computes them, rounded to 8 decimals; every
bound is strict and must hold at every sample.

Shapes: states ``(R, T, 11)``, signals ``(R, T)``, checks ``(R, 6)``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows
from navsim_lite.metrics.savgol import savgol_operator
from navsim_lite.simulation.state import StateIndex

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "comfort"

COMFORT_CHECKS = ("lon_acceleration", "lat_acceleration", "jerk", "lon_jerk", "yaw_accel", "yaw_rate")
LON_ACCELERATION_BOUNDS = (-4.05, 2.40)  # m/s^2
MAX_ABS_LAT_ACCELERATION = 4.89  # m/s^2
MAX_ABS_JERK = 8.37  # m/s^3
MAX_ABS_LON_JERK = 4.13  # m/s^3
MAX_ABS_YAW_ACCELERATION = 1.93  # rad/s^2
MAX_ABS_YAW_RATE = 0.95  # rad/s
DECIMALS = 8


def _filter(signal: np.ndarray, window: int, poly_order: int, order: int, interval_s: float) -> np.ndarray:
    operator = savgol_operator(signal.shape[-1], window, poly_order, order, float(interval_s))
    # A stacked (row by row) product, so that a row's result does not depend on the batch size.
    return (signal[..., None, :] @ operator)[..., 0, :]


def smoothed_acceleration(acceleration: np.ndarray, window_length: int = 8) -> np.ndarray:
    """Quadratic Savitzky-Golay smoothing of ``(P, T)`` accelerations (window capped at T)."""
    return np.round(_filter(acceleration, window_length, 2, 0, 1.0), DECIMALS)


def derivative(
    signal: np.ndarray, interval_s: float, window_length: int = 5, poly_order: int = 2, order: int = 1
):
    """Savitzky-Golay derivative of ``(P, T)`` samples at a uniform ``interval_s``."""
    return _filter(signal, window_length, poly_order, order, interval_s)


def phase_unwrap(headings: np.ndarray) -> np.ndarray:
    """nuPlan's unwrap: subtract 2*pi times the cumulative rounded jumps."""
    two_pi = 2.0 * np.pi
    adjustments = np.zeros_like(headings)
    adjustments[..., 1:] = np.cumsum(np.round(np.diff(headings, axis=-1) / two_pi), axis=-1)
    return headings - two_pi * adjustments


def jerk(acceleration: np.ndarray, interval_s: float, window_length: int) -> np.ndarray:
    """Rounded derivative of the (window-8) smoothed acceleration."""
    return np.round(derivative(smoothed_acceleration(acceleration), interval_s, window_length), DECIMALS)


def yaw_rate(unwrapped_headings: np.ndarray, interval_s: float) -> np.ndarray:
    """Rounded derivative of headings already unwrapped (`phase_unwrap`, done once for both yaw signals)."""
    return np.round(derivative(unwrapped_headings, interval_s), DECIMALS)


def yaw_acceleration(unwrapped_headings: np.ndarray, interval_s: float, poly_order: int = 3) -> np.ndarray:
    return np.round(derivative(unwrapped_headings, interval_s, poly_order=poly_order, order=2), DECIMALS)


# The strict (low, high) bounds of the six signals, in the order of `COMFORT_CHECKS`.
_LOW, _HIGH = np.array(
    [
        LON_ACCELERATION_BOUNDS,
        (-MAX_ABS_LAT_ACCELERATION, MAX_ABS_LAT_ACCELERATION),
        (-MAX_ABS_JERK, MAX_ABS_JERK),
        (-MAX_ABS_LON_JERK, MAX_ABS_LON_JERK),
        (-MAX_ABS_YAW_ACCELERATION, MAX_ABS_YAW_ACCELERATION),
        (-MAX_ABS_YAW_RATE, MAX_ABS_YAW_RATE),
    ]
).T


def comfort_checks(
    states: np.ndarray,
    interval_s: float = 0.1,
    lon_lat_window: int | None = None,
    jerk_window: int | None = None,
    lon_acceleration: np.ndarray | None = None,
    lat_acceleration: np.ndarray | None = None,
) -> np.ndarray:
    """The six comfort booleans ``(P, 6)`` (order `COMFORT_CHECKS`) of states ``(P, T, 11)``.

    v1.1 defaults: the lon/lat accelerations are smoothed with one quadratic over all T samples and the
    jerk derivative window is T. v2's history comfort passes window 8 / min(15, T) and accelerations
    shifted to the vehicle centre; the jerk magnitude always uses the rear-axle values."""
    num_steps = states.shape[1]
    ax = states[..., StateIndex.ACCELERATION_X]
    ay = states[..., StateIndex.ACCELERATION_Y]
    lon = ax if lon_acceleration is None else lon_acceleration
    lat = ay if lat_acceleration is None else lat_acceleration
    lon_lat_window = num_steps if lon_lat_window is None else lon_lat_window
    jerk_window = num_steps if jerk_window is None else jerk_window
    headings = phase_unwrap(states[..., StateIndex.HEADING])
    # Signals filtered by one operator go through one stacked product (each row's result is its own, so
    # this is what filtering them one by one gives).
    lon_lat = smoothed_acceleration(np.stack([lon, lat]), lon_lat_window)
    jerks = jerk(np.stack([np.hypot(ax, ay), lon]), interval_s, jerk_window)
    signals = np.stack(
        [*lon_lat, *jerks, yaw_acceleration(headings, interval_s), yaw_rate(headings, interval_s)]
    )  # (6, P, T)
    per_signal = (-1,) + (1,) * (signals.ndim - 1)
    within = np.all((signals > _LOW.reshape(per_signal)) & (signals < _HIGH.reshape(per_signal)), axis=-1)
    return np.ascontiguousarray(np.moveaxis(within, 0, -1))


def comfort(checks: np.ndarray) -> np.ndarray:
    """``(P,)``: 1 when all six checks pass."""
    return np.where(checks.all(axis=-1), 1.0, 0.0)


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    """C ``(R,)``; details: the six checks ``(R, 6)``."""
    checks = comfort_checks(rows.states, rows.interval_s)
    c = comfort(checks)
    explanations = []
    for p in explained_rows(c < 1.0, rows.explain):
        failed = [name for name, ok in zip(COMFORT_CHECKS, checks[p], strict=True) if not ok]
        explanations.append(
            (p, Explanation(NAME, None, None, f"outside comfort bounds: {', '.join(failed)}"))
        )
    return MetricOutput(c, explanations, {"comfort_checks": checks})
