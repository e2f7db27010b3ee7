"""One synthetic log from one seed: design a town, simulate it with SUMO, convert, check, and retry
(deterministically, with the next attempt's seed) until every invariant holds."""

from __future__ import annotations

import tempfile
from dataclasses import asdict
from pathlib import Path

import numpy as np

from navsim_lite.errors import NavsimLiteError
from navsim_lite.scene import PACIFICA, TICK_US, Log, LogMetadata, TrackType
from navsim_lite.scenes.synthetic.command import LOOKAHEAD_M, driving_commands, route_extension
from navsim_lite.scenes.synthetic.convert import ego_states, tracks, traffic_lights
from navsim_lite.scenes.synthetic.invariants import check_log
from navsim_lite.scenes.synthetic.jaywalker import maybe_add_jaywalker
from navsim_lite.scenes.synthetic.network_map import sumo_to_map
from navsim_lite.scenes.synthetic.town import build_network, design_town
from navsim_lite.scenes.synthetic.traffic import DriverStyle, simulate
from navsim_lite.scenes.synthetic.version import GENERATOR_VERSION, sumo_version

GENERATOR = "navsim_lite.scenes.synthetic"
LOG_TICKS = 200  # 20 s at 10 Hz
TAIL_TICKS = 80  # simulated after the log so that commands near its end see the road ahead
TRACK_RADIUS_M = 80.0  # objects that come this close to the ego at some tick are logged
MIN_EGO_TRAVEL_M = 15.0  # a log where the human sits in a jam for 20 s teaches nothing
MAX_ATTEMPTS = 12


class GenerationError(NavsimLiteError):
    pass


def generate_log(name: str, seed: int, num_ticks: int = LOG_TICKS) -> Log:
    """The synthetic log ``name`` for ``seed``; identical for identical arguments.

    Attempts that fail (the ego cannot be inserted, stays in a jam, or breaks an invariant) are dropped
    and the next attempt uses the seed sequence ``(seed, attempt)``."""
    reasons = []
    for attempt in range(MAX_ATTEMPTS):
        try:
            log = _attempt(name, seed, attempt, num_ticks)
        except _Rejected as rejected:
            reasons.append(str(rejected))
            continue
        problems = check_log(log)
        if not problems:
            return log
        reasons.append(problems[0])
    raise GenerationError(
        f"log {name!r} seed {seed}: no valid attempt in {MAX_ATTEMPTS}: {'; '.join(reasons[:3])}"
    )


class _Rejected(Exception):
    pass


def _attempt(name: str, seed: int, attempt: int, num_ticks: int) -> Log:
    import sumolib

    rng = np.random.default_rng([seed, attempt])
    sumo_seed = int(rng.integers(0, 2**31 - 1))
    with tempfile.TemporaryDirectory(prefix="navsim-lite-town-") as folder:
        folder = Path(folder)
        town = design_town(rng)
        net_path = build_network(town, folder, sumo_seed)
        net = sumolib.net.readNet(str(net_path), withInternal=True, withPedestrianConnections=True)
        style = DriverStyle.sample(rng)
        try:
            recording = simulate(
                net, net_path, folder, rng, style, num_ticks + TAIL_TICKS, sumo_seed, town.curved_edge_ids()
            )
        except RuntimeError as error:
            raise _Rejected(str(error)) from error
    map_ = sumo_to_map(net, f"town-{seed}-{attempt}", town.carparks)
    ego_all, arc = ego_states(recording)
    if arc[num_ticks - 1] - arc[0] < MIN_EGO_TRAVEL_M:
        raise _Rejected(f"the ego drove only {arc[num_ticks - 1] - arc[0]:.1f} m")
    ego = ego_all.select(slice(0, num_ticks))
    ego_xy = np.stack([ego.x, ego.y], axis=1)

    def near_ego(track, ticks):
        front = np.asarray(track.front)[: len(ticks)]
        return bool((np.linalg.norm(front - ego_xy[ticks], axis=1) < TRACK_RADIUS_M).any())

    track_set = tracks(recording, num_ticks, net, near_ego)
    track_set = maybe_add_jaywalker(np.random.default_rng([seed, attempt, 1]), track_set, ego, PACIFICA, map_)
    route = _route_roadblocks(recording.ego_route, map_)
    extension = route_extension(
        map_, recording.ego_lane[-1], recording.ego_route, recording.ego_route_index[-1], 2 * LOOKAHEAD_M[1]
    )
    commands = driving_commands(
        recording.ego_front,
        arc,
        ego_all.vx,
        recording.ego_lane,
        extension,
        PACIFICA.front_length,
        num_ticks,
    )
    metadata = LogMetadata(
        source="synthetic",
        generator=GENERATOR,
        generator_version=GENERATOR_VERSION,
        seed=seed,
        licence="CC0-1.0",
        extra={
            "attempt": attempt,
            "sumo_version": sumo_version(),
            "driver_style": asdict(style),
            "junctions": sorted(kind for _, _, kind in town.nodes.values()),
            "roads": len(town.roads),
            "carparks": len(town.carparks),
        },
    )
    return Log(
        name=name,
        timestamps_us=np.arange(num_ticks, dtype=np.int64) * TICK_US,
        map=map_,
        ego=ego,
        tracks=track_set,
        traffic_lights=traffic_lights(recording, map_, num_ticks),
        route_roadblock_ids=route,
        driving_command=commands,
        metadata=metadata,
        vehicle=PACIFICA,
    )


def _route_roadblocks(edges: list[str], map_) -> tuple[str, ...]:
    """The ego's route as roadblock ids: each edge, then the connector to the next edge."""
    route = []
    for frm, to in zip(edges, [*edges[1:], None], strict=True):
        route.append(frm)
        if to is None:
            break
        connector = next((rb for rb in map_.roadblocks[frm].successors if rb.endswith(f":{frm}>{to}")), None)
        if connector is None:
            break
        route.append(connector)
    return tuple(route)


def count_types(log: Log) -> dict[str, int]:
    """How many tracks of each type a log holds (for reports)."""
    return {TrackType(t).name: int((log.tracks.types == t).sum()) for t in np.unique(log.tracks.types)}
