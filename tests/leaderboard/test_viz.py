"""``navsim-lite viz``: a token's rerun recording, read back with rerun's own reader (`rerun.chunk`)."""

from __future__ import annotations

import numpy as np
import pytest

from navsim_lite.cli import main
from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.results import SUB_SCORES, read_scores_csv
from navsim_lite.evaluation.scoring import default_scorer_factory
from navsim_lite.evaluation.sources import SceneDirSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import NoisyAgent
from tests.fixtures.roads import write_scene_dir

rerun = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

HOSTILE = "<script>alert(1)</script>"
TOKEN = "road-a.0015"  # the first test token: the one both runs score with --limit 1
TICKS = 56  # 15 history ticks, the current frame and 40 future ticks (4 s at 10 Hz)


class HostileNameAgent(NoisyAgent):
    name = f"noisy {HOSTILE}/x"  # entity path separators and markup in a run label


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("viz")
    scenes = write_scene_dir(root / "scenes")
    source = SceneDirSource(scenes, "test")
    for name, agent in [
        ("cv", "constant_velocity"),
        ("hostile", "tests.leaderboard.test_viz:HostileNameAgent"),
    ]:
        evaluate(
            EvaluationConfig(
                agent=AgentSpec(agent),
                source=source,
                scorer_factory=default_scorer_factory(source, root / "metric_cache"),
                out_dir=root / name,
                limit=1,
                progress=False,
            )
        )
    out = root / "token.rrd"
    args = ["viz", TOKEN, "--runs", str(root / "cv"), "--runs", str(root / "hostile")]
    assert main([*args, "--cache", str(root / "metric_cache"), "--out", str(out)]) == 0
    return root, out


def _chunks(path):
    by_entity: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        by_entity.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return by_entity


def _column(batches, name) -> list:
    return [
        value for batch in batches if name in batch.schema.names for value in batch.column(name).to_pylist()
    ]


def _times_s(batches) -> list[float]:
    return [t.total_seconds() for t in _column(batches, "time")]


def test_recording_holds_the_scene_over_time(recorded):
    _, out = recorded
    entities = _chunks(out)
    for path in ("/world/map/lanes", "/world/map/centerlines", "/world/map/crosswalk", "/world/human_log"):
        assert path in entities
    for path in ("/world/objects", "/world/ego", "/world/traffic_lights"):
        times = _times_s(entities[path])
        assert len(times) == len(set(times)) == TICKS
        assert min(times) == pytest.approx(-1.5) and max(times) == pytest.approx(4.0)
    assert sorted(set(_column(entities["/world/ego"], "tick"))) == list(range(TICKS))
    boxes = _column(entities["/world/objects"], "Boxes3D:centers")
    labels = _column(entities["/world/objects"], "Boxes3D:labels")
    assert all(len(b) == len(names) for b, names in zip(boxes, labels, strict=True)) and any(boxes)
    # the camera image and LiDAR sweep of the four 2 Hz history frames, the last at the current frame
    assert _times_s(entities["/camera"]) == pytest.approx([-1.5, -1.0, -0.5, 0.0])
    sweeps = [len(p) for p in _column(entities["/world/lidar"], "Points3D:positions") if p is not None]
    assert len(sweeps) == 4 and min(sweeps) > 1000


def test_each_run_has_its_plan_simulated_states_and_scores(recorded):
    root, out = recorded
    entities = _chunks(out)
    labels = {"cv": "constant_velocity", "hostile": HostileNameAgent.name}
    ego_now = next(
        c for c, t in zip(_column(entities["/world/ego"], "Boxes3D:centers"), _times_s(entities["/world/ego"]),
                          strict=True) if t == 0.0
    )  # fmt: skip
    for run, label in labels.items():
        part = rerun.escape_entity_path_part(label)
        assert "/" not in part.replace("\\/", "")  # one entity path part, whatever the label
        plan = _column(entities[f"/world/runs/{part}/plan"], "Points3D:positions")
        assert [len(p) for p in plan] == [8]
        sim = entities[f"/world/runs/{part}/ego"]
        assert _times_s(sim) == pytest.approx(np.arange(41) * 0.1)
        # the simulation starts from the logged ego state at the current frame
        np.testing.assert_allclose(_column(sim, "Boxes3D:centers")[0], ego_now, atol=1e-4)
        steps = [p for p in entities if p.startswith(f"/scores/{part}/steps/")]
        assert len(steps) == 4
        for path in steps:
            values = [v[0] for v in _column(entities[path], "Scalars:scalars")]
            assert len(values) == 41 and all(0.0 <= v <= 1.0 for v in values)
        row = next(r for r in read_scores_csv(root / run / "scores.csv") if r["token"] == TOKEN)
        for name in (*SUB_SCORES, "score"):
            (value,) = _column(entities[f"/scores/{part}/token/{name}"], "Scalars:scalars")
            assert value == [pytest.approx(row[name])]


@pytest.mark.parametrize(
    "case, expected",
    [
        ("unknown token", "'road-a.9999' is not a scene token"),
        ("no summary", "no summary.json"),
        ("token absent", "no plan for token 'road-a.0020' (its scores.csv has no such token)"),
        ("unwritable", "cannot write there"),
    ],
)
def test_bad_input_is_one_line(recorded, tmp_path, capsys, case, expected):
    root, _ = recorded
    token, runs, out = TOKEN, [root / "cv"], tmp_path / "out.rrd"
    if case == "unknown token":
        token = "road-a.9999"
    elif case == "no summary":
        (tmp_path / "empty").mkdir()
        runs = [tmp_path / "empty"]
    elif case == "token absent":
        token = "road-a.0020"
    else:
        (tmp_path / "file").write_text("")
        out = tmp_path / "file" / "out.rrd"
    args = ["viz", token, *[a for r in runs for a in ("--runs", str(r))], "--no-sensors"]
    assert main([*args, "--cache", str(root / "metric_cache"), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1
    assert not out.exists() and not list(tmp_path.rglob(".out.rrd.*"))  # nor a temporary file left
