"""Bird's-eye picture of a scene: map polygons, lanes, boxes, ego history and human future."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from navsim_lite.geometry.boxes import corners_of_boxes, ego_coords
from navsim_lite.scene import DrivingCommand, MapLayer, Scene, TrackType, TrafficLightStatus

AREA_STYLE = {
    MapLayer.ROADBLOCK: ("#d9d9d9", 1),
    MapLayer.INTERSECTION: ("#c8c8c8", 2),
    MapLayer.CARPARK_AREA: ("#e4d8b8", 2),
    MapLayer.WALKWAYS: ("#eef3e6", 0),
    MapLayer.CROSSWALK: ("#ffffff", 3),
}
TRACK_COLOURS = {
    TrackType.VEHICLE: "#1f77b4",
    TrackType.PEDESTRIAN: "#d62728",
    TrackType.BICYCLE: "#9467bd",
    TrackType.TRAFFIC_CONE: "#ff7f0e",
    TrackType.BARRIER: "#8c564b",
}
LIGHT_COLOURS = {
    TrafficLightStatus.GREEN: "#2ca02c",
    TrafficLightStatus.YELLOW: "#e6c300",
    TrafficLightStatus.RED: "#d62728",
}


def ego_box_corners(pose: np.ndarray, vehicle) -> np.ndarray:
    """``(4, 2)`` corners of the ego box at the rear-axle ``pose``."""
    return ego_coords(np.asarray(pose, dtype=np.float64)[None, None], vehicle)[0, 0, :4]


def draw_scene(ax, scene: Scene, view=None, radius_m: float = 60.0) -> int:
    """Draw ``scene``'s map (areas, lane lines, centrelines coloured by their light, the route) and the
    objects at its current frame (boxes, velocity arrows) on ``ax``, within ``radius_m`` of the ego.
    ``view`` maps global points ``(..., 2)`` to the axes' coordinates (default: as they are). Returns
    the number of objects drawn."""
    from matplotlib.patches import Polygon as PolygonPatch

    view = view or (lambda points: points)
    centre = scene.current_pose[:2]
    lo, hi = centre - radius_m, centre + radius_m

    def visible(ring):
        return (ring.max(axis=0) >= lo).all() and (ring.min(axis=0) <= hi).all()

    def line(points, **style):
        ax.plot(*view(np.asarray(points)[:, :2]).T, **style)

    for layer, (colour, z) in AREA_STYLE.items():
        for _, polygon in scene.map.polygons_of(layer):
            if visible(polygon.exterior):
                edge = "#999999" if layer == MapLayer.CROSSWALK else "none"
                ax.add_patch(
                    PolygonPatch(
                        view(polygon.exterior),
                        closed=True,
                        facecolor=colour,
                        edgecolor=edge,
                        lw=0.6,
                        zorder=z,
                    )
                )
    i = scene.current_index
    lights = scene.traffic_lights
    for lane in scene.map.lanes.values():
        if not visible(lane.centerline):
            continue
        if lane.layer == MapLayer.LANE:
            for boundary, kind in (
                (lane.left_boundary, lane.left_boundary_type),
                (lane.right_boundary, lane.right_boundary_type),
            ):
                line(boundary, color="white", lw=1.0, ls="--" if kind.value == "DASHED" else "-", zorder=4)
        colour, width = "#b0b0b0", 0.5
        if lane.traffic_light_id is not None:
            status = lights.status(i, lane.traffic_light_id)
            colour, width = LIGHT_COLOURS.get(status, colour), 1.2
        line(lane.centerline, color=colour, lw=width, alpha=0.8, zorder=5)
    route = set(scene.route_roadblock_ids)
    for lane in scene.map.lanes_of_roadblocks(
        [rb for rb in scene.route_roadblock_ids if rb in scene.map.roadblocks]
    ):
        if visible(lane.centerline) and lane.roadblock_id in route:
            line(lane.centerline, color="#17becf", lw=2.5, alpha=0.25, zorder=5)
    tracks = scene.tracks
    valid = np.flatnonzero(tracks.valid[i])
    corners = corners_of_boxes(tracks.boxes(i)[valid])
    for j, box in zip(valid, corners, strict=True):
        colour = TRACK_COLOURS.get(TrackType(int(tracks.types[j])), "#7f7f7f")
        ax.add_patch(
            PolygonPatch(
                view(box), closed=True, facecolor=colour, edgecolor="black", lw=0.5, alpha=0.85, zorder=7
            )
        )
        velocity = np.array([tracks.vx[i, j], tracks.vy[i, j]])
        if np.hypot(*velocity) > 0.3:
            start = np.array([tracks.x[i, j], tracks.y[i, j]])
            tail, head = view(np.stack([start, start + velocity]))
            ax.arrow(*tail, *(head - tail), width=0.08, color=colour, zorder=8)
    ego_box = ego_box_corners(scene.current_pose, scene.vehicle)
    ax.add_patch(
        PolygonPatch(view(ego_box), closed=True, facecolor="#ff9896", edgecolor="#d62728", lw=1.2, zorder=11)
    )
    return len(valid)


def literal_text(draw):
    """Decorates a function that builds a figure: the strings in it (agent names, run folders, tokens:
    user strings all) are drawn as they are. Matplotlib would read ``$...$`` in them as mathtext, drawing
    another label (``a$x^2$b``) or failing on a malformed formula (``a$x^$b``)."""

    @functools.wraps(draw)
    def drawn_literally(*args, **kwargs):
        import matplotlib

        with matplotlib.rc_context({"text.parse_math": False}):
            return draw(*args, **kwargs)

    return drawn_literally


@literal_text
def plot_scene(scene: Scene, out: Path, radius_m: float = 60.0) -> Path:
    """Write a PNG of ``scene`` at its current frame, centred on the ego, ``radius_m`` around it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    centre = scene.current_pose[:2]
    lo, hi = centre - radius_m, centre + radius_m
    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
    ax.set_facecolor("#f7f7f2")
    num_objects = draw_scene(ax, scene, radius_m=radius_m)
    i = scene.current_index
    ego = scene.ego
    ax.plot(ego.x[: i + 1], ego.y[: i + 1], color="#555555", lw=2, zorder=9, label="ego history")
    ax.plot(ego.x[i:], ego.y[i:], color="#2ca02c", lw=2, zorder=9, label="human future (5 s)")
    future = [i + 5 * k for k in range(1, 11) if i + 5 * k < len(ego.x)]
    ax.scatter(ego.x[future], ego.y[future], s=10, color="#2ca02c", zorder=10)
    command = DrivingCommand(int(scene.driving_command[i])).name
    speed = ego.vx[i]
    ax.set_title(f"{scene.token}   command {command}   ego {speed:.1f} m/s   {num_objects} objects")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.legend(loc="lower left", fontsize=8)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp.png")
    fig.savefig(tmp, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(out)
    return out
