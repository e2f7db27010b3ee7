"""``navsim-lite features build`` on a tiny scene folder: builds, then keeps what is built."""

from __future__ import annotations

from navsim_lite.cli import main
from tests.features.helpers import SPLIT, write_scene_dir


def test_build_the_shared_builders_then_resume(tmp_path, capsys):
    scenes = write_scene_dir(tmp_path / "scenes", names=("road-a",))
    args = [
        "features",
        "build",
        "--split",
        SPLIT,
        "--scenes",
        str(scenes),
        "--cache",
        str(tmp_path / "cache"),
    ]
    assert main(args) == 0
    first = capsys.readouterr().out.strip().splitlines()[-1]
    assert "3 tokens of train" in first and "3 built, 0 kept" in first and " MB, " in first
    folders = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert folders == [
        "agent_boxes-v1",
        "bev_semantic-v1",
        "camera_front-v1",
        "lidar_bev-v1",
        "status_transfuser-v1",
        "trajectory_8x0.5s-v1",
    ]
    assert main(args) == 0
    assert "0 built, 3 kept" in capsys.readouterr().out


def test_build_an_agents_builders(tmp_path, capsys):
    scenes = write_scene_dir(tmp_path / "scenes")
    cache = tmp_path / "cache"
    args = ["features", "build", "--split", SPLIT, "--scenes", str(scenes), "--cache", str(cache)]
    assert main([*args, "--agent", "ego_status_mlp", "--workers", "2"]) == 0
    assert "6 built, 0 kept" in capsys.readouterr().out
    assert sorted(p.name for p in cache.iterdir()) == ["ego_status_v1-v1", "trajectory_8x0.5s-v1"]


def test_unknown_split_is_one_line(tmp_path, capsys):
    scenes = write_scene_dir(tmp_path / "scenes", names=("road-a",))
    assert main(["features", "build", "--split", "nope", "--scenes", str(scenes)]) == 1
    assert "nope" in capsys.readouterr().err


def test_an_agent_without_builders_is_one_line(tmp_path, capsys):
    scenes = write_scene_dir(tmp_path / "scenes", names=("road-a",))
    args = ["features", "build", "--split", SPLIT, "--scenes", str(scenes), "--agent", "constant_velocity"]
    assert main(args) == 1
    assert "no feature or target builders" in capsys.readouterr().err
