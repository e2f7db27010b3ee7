"""The leaderboard site in a real browser: headless Chromium (Debian's chromium package) opens the index
and a token page from file://, takes screenshots, and the DOM and the console are checked: one table row
per agent, the sort script ran (a ``#sort=`` address re-orders the rows), no console message at all.

Skipped where /usr/bin/chromium is absent, unless NAVSIM_LITE_REQUIRE_BROWSER=1 (CI), where it fails.
NAVSIM_LITE_SCREENSHOTS=DIR also copies the screenshots there."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from navsim_lite.leaderboard import load_runs
from navsim_lite.leaderboard.site import build_site, slug
from tests.leaderboard.helpers import hostile_runs

CHROMIUM = Path("/usr/bin/chromium")
# without the networking flags chromium waits for the network on a closed machine
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-logging=stderr",
    "--v=0",
    "--window-size=1400,1000",
)
CONSOLE_LINE = re.compile(r":CONSOLE[:(]")  # chromium's log line of any console message of a page


@pytest.fixture(scope="module")
def chromium() -> Path:
    if not CHROMIUM.is_file():
        message = f"{CHROMIUM} is absent: install Debian's chromium package to check the site in a browser"
        if os.environ.get("NAVSIM_LITE_REQUIRE_BROWSER") == "1":
            pytest.fail(f"NAVSIM_LITE_REQUIRE_BROWSER=1 but {message}")
        pytest.skip(message)
    return CHROMIUM


def _open(chromium: Path, url: str, profile: Path, *action: str) -> tuple[str, list[str]]:
    """Chromium's stdout and the console lines it logged for ``url``, with a fresh profile."""
    done = subprocess.run(
        [str(chromium), *FLAGS, f"--user-data-dir={profile}", *action, url],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout, [line for line in done.stderr.splitlines() if CONSOLE_LINE.search(line)]


def _screenshot(chromium: Path, url: str, tmp_path: Path, name: str) -> Path:
    path = tmp_path / name
    _, console = _open(chromium, url, tmp_path / f"profile-{name}", f"--screenshot={path}")
    assert not console, console
    assert path.read_bytes().startswith(b"\x89PNG") and path.stat().st_size > 10_000  # not a blank page
    shots = os.environ.get("NAVSIM_LITE_SCREENSHOTS")
    if shots:
        Path(shots).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(shots) / name)
    return path


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> tuple[Path, list]:
    runs = load_runs(hostile_runs(tmp_path_factory.mktemp("browser-runs")).values())
    out = tmp_path_factory.mktemp("browser-site")
    build_site(runs, out, token_pages=1)
    return out, runs


def test_console_messages_are_caught(chromium, tmp_path):
    """The check below can fail: a page with a script error logs a console line."""
    page = tmp_path / "broken.html"
    page.write_text("<!DOCTYPE html><html><body><script>undefinedFunction();</script></body></html>")
    _, console = _open(chromium, page.as_uri(), tmp_path / "profile", "--dump-dom")
    assert any("undefinedFunction" in line for line in console)


def test_index_and_token_page_render_without_console_errors(chromium, site, tmp_path):
    out, runs = site
    index = (out / "index.html").as_uri()
    dom, console = _open(chromium, index, tmp_path / "profile-dom", "--dump-dom")
    assert not console, console
    assert dom.count('<tr data-rank="') == len(runs)  # one row per agent
    _screenshot(chromium, index, tmp_path, "index.png")
    token_page = next((out / "tokens").glob("*.html"))
    dom, console = _open(chromium, token_page.as_uri(), tmp_path / "profile-token", "--dump-dom")
    assert not console, console
    assert f'src="{token_page.stem}.png"' in dom and token_page.stem == slug(token_page.stem[:-9])
    _screenshot(chromium, token_page.as_uri(), tmp_path, "token.png")


def test_the_sort_script_reorders_the_rows(chromium, site, tmp_path):
    out, runs = site
    written = [r.agent for r in runs]  # PDMS order, best first: the page without JavaScript
    dom, console = _open(
        chromium, f"{(out / 'index.html').as_uri()}#sort=pdms-asc", tmp_path / "p", "--dump-dom"
    )
    assert not console, console
    body = dom[dom.index("<tbody>") : dom.index("</tbody>")]
    rows = re.findall(r'<tr data-rank="(\d+)">(.*?)</tr>', body)
    # data-v of a row: rank, tokens, failed, the six sub-scores, PDMS, ...
    pdms = [float(re.findall(r'data-v="([^"]*)"', cells)[9]) for _, cells in rows]
    assert len(rows) == len(written) and pdms == sorted(pdms)  # worst PDMS first now
    assert int(rows[0][0]) > 1  # the rows moved: the page is written best first
    assert 'data-key="pdms" data-type="number" title="click to sort" aria-sort="ascending"' in dom
