"""What a training run records about its code and data, so that two checkpoints can be told apart."""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import subprocess
from pathlib import Path
from typing import Any

# navsim-lite's packages (agents/, metrics/, scenes/ and leaderboard/ are installed under navsim_lite).
_PACKAGES = (
    "navsim_lite",
    "navsim_lite.agents",
    "navsim_lite.metrics",
    "navsim_lite.scenes",
    "navsim_lite.leaderboard",
)


def code_version(agent_class: type) -> dict[str, Any]:
    """The git commit of the checkout (None outside one), whether it had uncommitted changes, and a
    digest of the Python sources of navsim-lite and of the agent's module (a plugin's lives elsewhere)."""
    files: set[Path] = set()
    for name in _PACKAGES:
        spec = importlib.util.find_spec(name)
        for location in (spec.submodule_search_locations or []) if spec else []:
            files.update(Path(location).resolve().rglob("*.py"))
    files.add(Path(inspect.getfile(agent_class)).resolve())
    digest = hashlib.blake2b(digest_size=16)
    for path in sorted(files):
        digest.update(str(path.name).encode())
        digest.update(path.read_bytes())
    checkout = Path(inspect.getfile(code_version)).resolve().parents[2]
    commit = _git(checkout, "rev-parse", "HEAD")
    dirty = _git(checkout, "status", "--porcelain", "--untracked-files=no")
    return {
        "git_commit": commit,
        "git_dirty": None if commit is None else bool(dirty),
        "source_digest": digest.hexdigest(),
    }


def _git(checkout: Path, *args: str) -> str | None:
    if not (checkout / ".git").exists():
        return None
    try:
        done = subprocess.run(["git", "-C", str(checkout), *args], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None
