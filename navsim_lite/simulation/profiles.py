"""Scorer profiles: ``navsim-v1.1`` reproduces the official numerics, ``corrected`` fixes its quirks.

`PROFILES` is the one list of profile names: the simulator, the scorer, the metric cache, PDM-Closed and
the CLI all check names against it (`check_profile`)."""

from __future__ import annotations

from dataclasses import dataclass

from navsim_lite.errors import InputError


@dataclass(frozen=True)
class SimulationProfile:
    name: str
    # NAVSIM's ``_make_banded_difference_matrix`` overwrites its +1 band, so the "jerk" penalty is a ridge
    # penalty on accelerations (navsim#52); the corrected matrix penalises acceleration differences.
    buggy_jerk_matrix: bool
    # NAVSIM solves the velocity fit with ``np.linalg.pinv``; the corrected profile uses an inverse. (The
    # curvature fit is solved exactly in both; pinv equals the inverse there, see lqr._fit_curvature.)
    pseudo_inverse: bool
    # NAVSIM converts float seconds to integer microseconds with ``int(t * 1e6)``, which moves the
    # interpolation nodes by up to ~1 us at realistic timestamps; the corrected profile uses exact offsets.
    microsecond_truncation: bool


PROFILES = {
    "navsim-v1.1": SimulationProfile("navsim-v1.1", True, True, True),
    "corrected": SimulationProfile("corrected", False, False, False),
}


def check_profile(profile: str) -> None:
    """Refuse a name that is not a scorer profile, with the known names."""
    if profile not in PROFILES:
        raise InputError(f"unknown scorer profile {profile!r} (known: {', '.join(PROFILES)})")


def get_profile(profile: str | SimulationProfile) -> SimulationProfile:
    if isinstance(profile, SimulationProfile):
        return profile
    check_profile(profile)
    return PROFILES[profile]
