"""Fast, clean feedback: building the CLI (what ``navsim-lite --help`` and every usage error pay for)
imports no heavy library, and finding the bundled scenes (what an early input error on them pays for)
does not import the scene generator, checked in a fresh interpreter, where nothing was imported before;
help labels flags with no type."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

HEAVY = ("torch", "casadi", "ray", "sumolib", "libsumo", "traci", "rerun", "trimesh", "fcl", "matplotlib",
         "numba", "scipy")  # fmt: skip


def _imported(code: str, env: dict[str, str] | None = None) -> list[str]:
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, env=env
    )
    return json.loads(result.stdout.strip().splitlines()[-1])


def _heavy(modules: list[str]) -> list[str]:
    return [name for name in modules if name.split(".")[0] in HEAVY]


def test_building_the_cli_imports_no_heavy_module():
    assert _heavy(_imported("from navsim_lite.cli import build_app\nbuild_app()")) == []


def test_finding_the_bundled_scenes_does_not_import_the_generator(bundled_scenes, tmp_path):
    from navsim_lite.scenes.synthetic.version import GENERATOR_VERSION

    shutil.copytree(bundled_scenes, tmp_path / f"default-scenes-v{GENERATOR_VERSION}")
    env = {**os.environ, "NAVSIM_LITE_CACHE": str(tmp_path)}
    modules = _imported("from navsim_lite.scenes.default import default_scene_dir\ndefault_scene_dir()", env)
    assert "navsim_lite.scenes.synthetic.generator" not in modules and _heavy(modules) == []


def test_help_labels_no_flag_with_a_type(capsys):
    from navsim_lite.cli import main

    assert main(["eval", "--help"]) == 0
    help_text = capsys.readouterr().out
    assert "--resume" in help_text and "--progress / --no-progress" in help_text
    assert "<bool>" not in help_text and "--agent <str>" in help_text
