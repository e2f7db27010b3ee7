"""Leaderboard: run folders -> HTML report (ranking, escaping, embedded plots) and rerun recordings."""

from __future__ import annotations

import base64
import re

import pytest

from navsim_lite.cli import main
from navsim_lite.errors import InputError
from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.leaderboard import load_runs
from navsim_lite.leaderboard.report import most_contested_token, render_report
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import NoisyAgent, fake_scorer_factory
from tests.fixtures.roads import mapless_log, mapless_logs
from tests.leaderboard.helpers import HOSTILE, ScriptNameAgent, logs_with_a_hostile_token

_logs = logs_with_a_hostile_token


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for name, agent in [("cv", "constant_velocity"), ("noisy", "tests.evaluation.helpers:NoisyAgent")]:
        evaluate(
            EvaluationConfig(
                agent=AgentSpec(agent),
                source=LogsSource(_logs(), split="test"),
                scorer_factory=fake_scorer_factory,
                out_dir=root / name,
                chunk_size=8,
                progress=False,
            )
        )
    return root


def test_runs_are_ranked_by_pdms(runs):
    loaded = load_runs([runs / "noisy", runs / "cv"])
    assert [r.agent for r in loaded] == ["constant_velocity", "noisy"]
    assert loaded[0].pdms > loaded[1].pdms
    assert len(loaded[0].plans) == 35  # every token planned, also the one whose scoring failed


def test_report_escapes_user_text_and_embeds_figures(runs):
    page = render_report(load_runs([runs / "cv", runs / "noisy"]), title=f"board {HOSTILE}")
    assert HOSTILE not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(images) >= 3
    assert all(base64.b64decode(i).startswith(b"\x89PNG") for i in images)
    assert "scoring failed: RuntimeError: no metric cache entry" in page
    assert "ep_explanation: reached x = " in page


class MathNameAgent(NoisyAgent):
    name = "a$x^2$b"  # valid mathtext: would be drawn as a x-squared b


class BadMathNameAgent(NoisyAgent):
    name = "a$x^$b"  # malformed mathtext: matplotlib raised ValueError


def test_report_draws_user_strings_literally_and_escapes_them(tmp_path, monkeypatch):
    import matplotlib.text

    from navsim_lite.leaderboard import plots

    agents = [MathNameAgent, BadMathNameAgent, ScriptNameAgent]
    for agent in agents:
        evaluate(
            EvaluationConfig(
                agent=AgentSpec(f"{agent.__module__}:{agent.__name__}"),
                source=LogsSource(mapless_logs(), split="test"),
                scorer_factory=fake_scorer_factory,
                out_dir=tmp_path / agent.__name__,
                progress=False,
            )
        )
    texts = []
    draw_png = plots._png

    def recording_png(figure):
        texts.extend(t for t in figure.findobj(matplotlib.text.Text) if t.get_text())
        return draw_png(figure)

    monkeypatch.setattr(plots, "_png", recording_png)
    page = render_report(load_runs([tmp_path / agent.__name__ for agent in agents]))
    assert {agent.name for agent in agents} <= {t.get_text() for t in texts}  # the legends
    assert not [t.get_text() for t in texts if t.get_parse_math()]
    assert HOSTILE not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "a$x^2$b" in page and "a$x^$b" in page


def test_scene_picture_of_a_token_with_dollars_is_drawn(tmp_path):
    from navsim_lite.scenes.plot import plot_scene

    log = mapless_log("a$x^$b", 5.0)  # a log name from a hand-written index.json: any string
    out = plot_scene(log.scene(log.tokens()[0]), tmp_path / "scene.png")
    assert out.read_bytes().startswith(b"\x89PNG")


def test_leaderboard_cli_writes_the_report(runs, tmp_path, capsys):
    out = tmp_path / "board.html"
    assert main(["leaderboard", str(runs / "cv"), str(runs / "noisy"), "--out", str(out)]) == 0
    assert out.read_text().count("<details>") == 35
    assert main(["leaderboard", str(tmp_path / "nothing"), "--out", str(out)]) == 1
    assert "not a run folder" in capsys.readouterr().err


def test_rerun_recording_of_the_most_contested_token(runs, tmp_path):
    pytest.importorskip("rerun")
    from navsim_lite.leaderboard.recording import RunTrace, record_token

    loaded = load_runs([runs / "cv", runs / "noisy"])
    token = most_contested_token(loaded)
    scene = LogsSource(_logs()).scene(token)
    path = record_token(scene, [RunTrace(r.agent, r.plans[token]) for r in loaded], tmp_path / "token.rrd")
    data = path.read_bytes()
    assert data[:4] == b"RRF2" and len(data) > 1000


def test_unfinished_run_is_refused(tmp_path):
    (tmp_path / "run").mkdir()
    with pytest.raises(InputError, match="no summary.json"):
        load_runs([tmp_path / "run"])


def test_report_warns_when_scorers_differ(runs, tmp_path):
    import json
    import shutil

    shutil.copytree(runs / "cv", tmp_path / "cv")
    summary = json.loads((tmp_path / "cv" / "summary.json").read_text())
    summary["scorer"]["version"] = "other"
    (tmp_path / "cv" / "summary.json").write_text(json.dumps(summary))
    assert "different scorers" not in render_report(load_runs([runs / "cv", runs / "noisy"]))
    assert "different scorers (fake 0, fake other)" in render_report(
        load_runs([tmp_path / "cv", runs / "noisy"])
    )


def test_plan_pictures_draw_the_scene_and_numbers_read_rounded(runs):
    loaded = load_runs([runs / "cv", runs / "noisy"])
    asked = []

    def scene_of(token):
        asked.append(token)
        return LogsSource(_logs()).scene(token)

    page = render_report(loaded, scene_of=scene_of)
    assert asked and asked[0] == most_contested_token(loaded)  # the pictures' tokens get their scenes
    details = page[page.index("<h2>Per-token results") :]
    assert not re.search(r"\d\.\d{7,}", details)  # 16.93, not 16.928844861982974


def test_plan_pictures_follow_the_ego_frame_convention():
    """x forward drawn upwards, y left-positive: a point ahead-left of an ego heading north (+y global)
    is at global x < x0; it maps to (y > 0, x > 0)."""
    import numpy as np

    from navsim_lite.leaderboard.plots import ego_frame_view

    view = ego_frame_view(np.array([10.0, 20.0, np.pi / 2]))
    horizontal, vertical = view(np.array([[8.0, 25.0]]))[0]
    assert horizontal == pytest.approx(2.0) and vertical == pytest.approx(5.0)
