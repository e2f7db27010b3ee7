"""``navsim-lite leaderboard --out DIR``: the static site (tables per split fingerprint with intervals,
agent and token pages), escaping in every page, offline links; ``--markdown``."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from navsim_lite.cli import main
from navsim_lite.leaderboard import load_runs
from navsim_lite.leaderboard.site import chosen_tokens, slug
from navsim_lite.leaderboard.table import headline_table, render_markdown
from tests.leaderboard.helpers import ESCAPED, HOSTILE, hostile_runs

HOSTILE_TOKEN = f"evil{HOSTILE}.0015"


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    return hostile_runs(tmp_path_factory.mktemp("site-runs"))


@pytest.fixture(scope="module")
def site(runs, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site") / "board"
    args = ["leaderboard", *map(str, runs.values()), "--out", str(out), "--token-pages", "3"]
    assert main([*args, "--token", HOSTILE_TOKEN]) == 0
    return out


def _pages(site: Path) -> list[Path]:
    return sorted(site.rglob("*.html"))


def test_site_has_an_index_agent_pages_and_token_pages(site):
    assert (site / "index.html").is_file() and (site / "assets" / "style.css").is_file()
    assert len(list((site / "agents").glob("*.html"))) == 4
    token_pages = list((site / "tokens").glob("*.html"))
    assert 3 <= len(token_pages) <= 4  # the asked token, then the 3 most contested (it may be one of them)
    assert (site / "tokens" / f"{slug(HOSTILE_TOKEN)}.html").is_file()
    assert len(list((site / "tokens").glob("*.png"))) == len(token_pages)  # a picture per token page


def test_every_page_escapes_user_strings(site):
    for page in _pages(site):
        text = page.read_text()
        assert HOSTILE not in text, page
        assert text.count("<script") == (page.name == "index.html"), page  # the sort script only
    index = (site / "index.html").read_text()
    assert ESCAPED in index and ESCAPED in (site / "tokens" / f"{slug(HOSTILE_TOKEN)}.html").read_text()


def test_pages_work_offline(site):
    """Every link and picture is a relative path to a file of the site: nothing is fetched."""
    for page in _pages(site):
        text = page.read_text()
        assert "http://" not in text and "https://" not in text, page
        for target in re.findall(r'(?:href|src)=["\']([^"\'#]+)', text):
            assert (page.parent / target).resolve().is_file(), f"{page}: {target}"


def test_index_table_rows_intervals_and_mode_columns(site, runs):
    index = (site / "index.html").read_text()
    assert index.count('<tr data-rank="') == 4
    summary = json.loads((runs["cv"] / "summary.json").read_text())
    low, high = summary["confidence_intervals"]["metrics"]["pdms"]
    assert f"<b>{100 * summary['metrics']['pdms']:.1f}</b>" in index
    assert f"[{100 * low:.1f}, {100 * high:.1f}]" in index
    assert 'data-key="oracle_pdms"' in index and 'data-key="k"' in index  # best-of-K for the multi-modal run
    assert "split test · fingerprint none · custom split (not ranked with canonical results)" in index


def test_agent_page_lists_failures_and_worst_tokens(site):
    page = next(p for p in (site / "agents").glob("*constant_velocity*.html")).read_text()
    assert "scoring failed: RuntimeError: no metric cache entry" in page  # the error column
    assert page.count('<figure class="hist">') == 7  # PDMS and six sub-scores
    assert "Worst 15 tokens" in page and "Terms below 1" in page


def test_token_page_has_the_picture_and_the_explanations(site):
    page = (site / "tokens" / f"{slug(HOSTILE_TOKEN)}.html").read_text()
    assert f'src="{slug(HOSTILE_TOKEN)}.png"' in page
    assert "ep_explanation: reached x = " in page  # the fake scorer's explanation column
    assert page.count('<tr><td><a href="../agents/') == 4  # every run, linked to its agent page


def test_token_choice_puts_asked_tokens_first_then_the_contested(runs):
    loaded = load_runs([runs["cv"]])
    first = chosen_tokens(loaded, 2)
    assert first[0] == "log-1.0035"  # a single run: its invalid token is its worst
    assert chosen_tokens(loaded, 2, ["log-0.0015"])[0] == "log-0.0015"
    with pytest.raises(Exception, match="no run scored this token"):
        chosen_tokens(loaded, 2, ["nope"])


def test_tables_are_grouped_by_split_fingerprint(runs, tmp_path, capsys):
    copies = {}
    for name, fingerprint, canonical in [("cv", "aaaa", True), ("noisy", "bbbb", False)]:
        copies[name] = shutil.copytree(runs[name], tmp_path / name)
        summary = json.loads((copies[name] / "summary.json").read_text())
        summary.update(split_fingerprint=fingerprint, split_canonical=canonical)
        (copies[name] / "summary.json").write_text(json.dumps(summary))
    out = tmp_path / "site"
    args = ["leaderboard", str(copies["noisy"]), str(copies["cv"]), runs["multi"], "--token-pages", "0"]
    assert main([*map(str, args), "--out", str(out)]) == 0
    index = (out / "index.html").read_text()
    headings = re.findall(r'<h2 class="split">(.*?)</h2>', index)
    assert len(headings) == 3 and index.count('<table class="sortable">') == 3
    assert "fingerprint aaaa · canonical split" in headings[0]  # canonical first
    assert any("fingerprint bbbb · custom split (not ranked with canonical results)" in h for h in headings)
    capsys.readouterr()
    assert main([*map(str, args), "--markdown"]) == 0
    printed = capsys.readouterr().out
    assert printed.count("### split test · fingerprint") == 3


def test_markdown_is_the_report_table(runs, tmp_path, capsys):
    paths = [runs["cv"], runs["noisy"]]
    assert main(["leaderboard", *map(str, paths), "--markdown", "--out", str(tmp_path / "s")]) == 0
    assert capsys.readouterr().out == render_markdown(headline_table(load_runs(paths)))
    assert not (tmp_path / "s").exists()  # --markdown prints and writes nothing


def test_seed_replicas_are_one_row(tmp_path):
    from tests.reporting.helpers import NOISY, fake_run

    paths = [fake_run(tmp_path / f"noisy{seed}", NOISY, seed=seed) for seed in (0, 1)]
    out = tmp_path / "site"
    args = [
        "leaderboard",
        *map(str, paths),
        "--out",
        str(out),
        "--seeds-group-by",
        "agent",
        "--token-pages",
        "1",
    ]
    assert main(args) == 0
    index = (out / "index.html").read_text()
    assert index.count('<tr data-rank="') == 1 and 'data-key="seeds"' in index and " ± " in index
