"""Comfort (v1 C, weight 2) and the signals v2's history comfort and extended comfort reuse
(pdm-score.md §3.7). Savitzky-Golay derivatives as nuPlan computes them, rounded to 8 decimals; every
bound is strict and must hold at every sample.

Shapes: states ``(R, T, 11)``, signals ``(R, T)``, checks ``(R, 6)``."""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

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


def comfort_signals(
    states: np.ndarray,
    interval_s: float = 0.1,
    lon_lat_window: int | None = None,
    jerk_window: int | None = None,
    lon_acceleration: np.ndarray | None = None,
    lat_acceleration: np.ndarray | None = None,
) -> np.ndarray:
    """The six rounded signals ``(6, P, T)`` (order `COMFORT_CHECKS`) of states ``(P, T, 11)``: smoothed
    lon/lat accelerations; the derivatives of the (window-8) smoothed acceleration magnitude and lon
    acceleration (jerk, lon jerk); the second and first derivatives of the unwrapped headings (yaw
    acceleration, poly order 3; yaw rate). Each rounded to `DECIMALS`.

    v1.1 defaults: the lon/lat accelerations are smoothed with one quadratic over all T samples and the
    jerk derivative window is T. v2's history comfort passes window 8 / min(15, T) and accelerations
    shifted to the vehicle centre; the jerk magnitude always uses the rear-axle values.

    The filters are numpy matrix products (two stacked calls: `_signal_operators`, then the jerk
    derivative); what lies between them (the unwrap, the stacking, the rounding) runs compiled, in the
    operations `phase_unwrap` and ``np.round`` use."""
    num_steps = states.shape[1]
    ax = states[..., StateIndex.ACCELERATION_X]
    ay = states[..., StateIndex.ACCELERATION_Y]
    lon = ax if lon_acceleration is None else lon_acceleration
    lat = ay if lat_acceleration is None else lat_acceleration
    lon_lat_window = num_steps if lon_lat_window is None else lon_lat_window
    jerk_window = num_steps if jerk_window is None else jerk_window
    # (6, P, T): lon, lat | acceleration magnitude, lon | unwrapped headings twice, each row filtered by
    # its own operator in one stacked product (row by row, so each row's result is its own filter's)
    inputs = _filter_inputs(lon, lat, np.hypot(ax, ay), states[..., StateIndex.HEADING])
    filtered = (inputs[:, :, None, :] @ _signal_operators(num_steps, lon_lat_window, float(interval_s)))[
        :, :, 0
    ]
    # the jerks differentiate the smoothed accelerations, rounded
    jerks = _filter(np.round(filtered[2:4], DECIMALS), jerk_window, 2, 1, interval_s)
    return _rounded_signals(filtered, jerks)


@lru_cache(maxsize=16)
def _signal_operators(num_samples: int, lon_lat_window: int, interval_s: float) -> np.ndarray:
    """``(6, 1, T, T)`` the filters of the six rows of `_filter_inputs`: the lon/lat smoothing (quadratic,
    ``lon_lat_window``), the window-8 smoothing of the jerk inputs, the yaw acceleration (cubic, second
    derivative, window 5) and the yaw rate (quadratic, first derivative, window 5)."""
    smoothing = savgol_operator(num_samples, lon_lat_window, 2, 0, 1.0)
    jerk_smoothing = savgol_operator(num_samples, 8, 2, 0, 1.0)
    yaw_acceleration = savgol_operator(num_samples, 5, 3, 2, interval_s)
    yaw_rate = savgol_operator(num_samples, 5, 2, 1, interval_s)
    stacked = np.stack([smoothing, smoothing, jerk_smoothing, jerk_smoothing, yaw_acceleration, yaw_rate])
    return stacked[:, None]


@njit(cache=True)
def _filter_inputs(lon, lat, magnitude, headings):
    """The filters' inputs ``(6, P, T)``: lon, lat, the acceleration magnitude, lon again, and the
    headings unwrapped as `phase_unwrap` does it (the rounded jumps summed in order, times 2 pi), twice."""
    num, num_steps = headings.shape
    two_pi = 2.0 * np.pi
    out = np.empty((6, num, num_steps))
    for r in range(num):
        running = 0.0
        for t in range(num_steps):
            out[0, r, t] = lon[r, t]
            out[1, r, t] = lat[r, t]
            out[2, r, t] = magnitude[r, t]
            out[3, r, t] = lon[r, t]
            if t > 0:
                jump = np.rint((headings[r, t] - headings[r, t - 1]) / two_pi)
                running = jump if t == 1 else running + jump
            out[4, r, t] = out[5, r, t] = headings[r, t] - two_pi * running
    return out


_SCALE = 10.0**DECIMALS  # numpy's np.round(x, DECIMALS): rint(x * 10**DECIMALS) / 10**DECIMALS


@njit(cache=True)
def _rounded_signals(filtered, jerks) -> np.ndarray:
    """The six signals ``(6, P, T)`` (the filtered rows, the jerks in rows 2 and 3) rounded as
    ``np.round(x, DECIMALS)`` does."""
    out = filtered.copy()
    out[2:4] = jerks
    return np.rint(out * _SCALE) / _SCALE


def comfort_checks(states: np.ndarray, interval_s: float = 0.1, **windows_and_accelerations) -> np.ndarray:
    """The six comfort booleans ``(P, 6)`` (order `COMFORT_CHECKS`) of states ``(P, T, 11)``: each signal
    of `comfort_signals` (which takes the same keywords) strictly within its bounds at every step."""
    return _within_bounds(comfort_signals(states, interval_s, **windows_and_accelerations), _LOW, _HIGH)


@njit(cache=True)
def _within_bounds(signals: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    num_signals, num, num_steps = signals.shape
    within = np.ones((num, num_signals), dtype=np.bool_)
    for k in range(num_signals):
        for r in range(num):
            for t in range(num_steps):
                if not (signals[k, r, t] > low[k] and signals[k, r, t] < high[k]):
                    within[r, k] = False
                    break
    return within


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
