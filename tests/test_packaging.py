"""The wheel installs agents/, metrics/, scenes/ and leaderboard/ as navsim_lite.* (never as top-level
packages that could collide with other distributions) and carries the package data agents need."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import REPO_ROOT

MAPPED = ("agents", "metrics", "scenes", "leaderboard")


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory) -> list[str]:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(out),
            str(REPO_ROOT),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = out.glob("navsim_lite-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        return archive.namelist()


def test_mapped_folders_install_under_navsim_lite(wheel_names):
    top_level = {name.split("/")[0] for name in wheel_names}
    assert not top_level & set(MAPPED), f"top-level packages leaked: {sorted(top_level & set(MAPPED))}"
    for folder in MAPPED:
        assert f"navsim_lite/{folder}/__init__.py" in wheel_names
    # subpackages of mapped folders are mapped too
    assert any(n.startswith("navsim_lite/scenes/synthetic/") for n in wheel_names)
    assert any(n.startswith("navsim_lite/agents/ego_status_mlp/") for n in wheel_names)


def test_package_data_is_in_the_wheel(wheel_names):
    for agent in ("ego_status_mlp", "transfuser", "diffusiondrive", "diffe2e"):
        assert f"navsim_lite/agents/{agent}/checkpoint.pt" in wheel_names
        assert f"navsim_lite/agents/{agent}/model.onnx" in wheel_names
    assert any(n.startswith("navsim_lite/io/schemas/") and n.endswith(".proto") for n in wheel_names)


def test_editable_install_imports_mapped_packages():
    import navsim_lite.agents
    import navsim_lite.leaderboard
    import navsim_lite.metrics
    import navsim_lite.scenes

    modules = (navsim_lite.agents, navsim_lite.metrics, navsim_lite.scenes, navsim_lite.leaderboard)
    for module, folder in zip(modules, MAPPED, strict=True):
        assert Path(module.__file__).parent.name == folder
