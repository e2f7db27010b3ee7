"""Where the runner's tokens come from. A source is picklable and cheap to pickle (paths, not loaded
scenes), so each worker opens its own copy."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from navsim_lite.errors import InputError
from navsim_lite.scene import AgentInput, Log, Scene

DEFAULT_SPLIT = "test"


def _bundled_split() -> str:
    from navsim_lite.scenes.default import DEFAULT_SPLIT as BUNDLED_SPLIT

    return BUNDLED_SPLIT


def built_in_scene_dir(split: str | None) -> Path:
    """Where the built-in scenes of ``split`` are (generated on first use): the canonical train, val and
    test splits (test when ``split`` is None), or the bundled mini set."""
    if split == _bundled_split():
        from navsim_lite.scenes.default import default_scene_dir

        return Path(default_scene_dir())
    from navsim_lite.scenes.canonical import CANONICAL_SPLITS, canonical_scene_dir

    if split is not None and split not in CANONICAL_SPLITS:
        raise InputError(
            f"--split {split!r}: the built-in scenes have {', '.join((*CANONICAL_SPLITS, _bundled_split()))}; "
            "pass --scenes DIR for a folder of your own"
        )
    return canonical_scene_dir(split or DEFAULT_SPLIT)


class SceneSource(Protocol):
    def tokens(self) -> list[str]: ...

    def agent_input(self, token: str) -> AgentInput: ...

    def scene(self, token: str) -> Scene: ...

    def describe(self) -> dict[str, Any]: ...


@dataclass
class SceneDirSource:
    """Every token of the logs in ``root``, narrowed to ``split`` where the folder has a split index; with
    ``root`` None, the built-in scenes of ``split`` (`built_in_scene_dir`: the canonical test split by
    default)."""

    root: Path | None = None
    split: str | None = None
    _scene_set: Any = field(default=None, init=False, repr=False, compare=False)

    def __getstate__(self):  # workers reopen the folder themselves
        return {"root": self.root, "split": self.split, "_scene_set": None}

    @property
    def scene_dir(self) -> Path:
        return Path(self.root) if self.root is not None else built_in_scene_dir(self.split)

    def _set(self):
        if self._scene_set is None:
            from navsim_lite.io import SceneSet

            if not self.scene_dir.is_dir():
                raise InputError(f"--scenes {self.scene_dir}: no such folder")
            self._scene_set = SceneSet(self.scene_dir)
        return self._scene_set

    def resolved_split(self) -> str | None:
        """The split whose tokens are evaluated: ``split``, which the folder's index must have; without
        ``split``: ``test``, or None (every token) where the folder has no index. A folder whose index has
        splits but no ``test``, and no ``split`` asked, is an error, so that a run never silently scores a
        mix of splits."""
        splits = list(self._set().splits())
        if self.split is not None:
            if not splits:
                raise InputError(
                    f"--split {self.split!r}: {self.scene_dir} has no split index (index.json); "
                    "leave --split out to score every token"
                )
            if self.split not in splits:
                raise InputError(f"--split {self.split!r}: {self.scene_dir} has splits {', '.join(splits)}")
            return self.split
        if not splits:
            return None
        if DEFAULT_SPLIT in splits:
            return DEFAULT_SPLIT
        raise InputError(
            f"{self.scene_dir} has no {DEFAULT_SPLIT!r} split: choose one of {', '.join(splits)} with --split"
        )

    def token_selection(self) -> str:
        """Which tokens `tokens` gives, in words: ``split NAME`` or every token of an unindexed folder."""
        split = self.resolved_split()
        return f"split {split}" if split is not None else "every token (the folder has no split index)"

    def tokens(self) -> list[str]:
        return sorted(self._set().tokens(self.resolved_split()))

    def agent_input(self, token: str) -> AgentInput:
        return self._set().agent_input(token)

    def scene(self, token: str) -> Scene:
        return self._set().scene(token)

    def log_path(self, log_name: str) -> Path:
        """The .mcap file of log ``log_name`` (the feature cache keys its shards by the file's bytes)."""
        return self._set().log_path(log_name)

    def describe(self) -> dict[str, Any]:
        return {
            "scenes": str(self.scene_dir.resolve()),  # resolved: a resume may name the folder another way
            "split": self.resolved_split(),
            "default_scenes": self.root is None,
        }


@dataclass
class LogsSource:
    """Tokens of in-memory `Log`s (programmatic use and tests)."""

    logs: Sequence[Log]
    split: str | None = None

    def _log(self, token: str) -> Log:
        for log in self.logs:
            if token.startswith(log.name + "."):
                return log
        raise KeyError(f"token {token!r} belongs to none of the logs")

    def tokens(self) -> list[str]:
        return sorted(t for log in self.logs for t in log.tokens())

    def agent_input(self, token: str) -> AgentInput:
        return self._log(token).agent_input(token)

    def scene(self, token: str) -> Scene:
        return self._log(token).scene(token)

    def describe(self) -> dict[str, Any]:
        return {"scenes": f"{len(self.logs)} in-memory logs", "split": self.split, "default_scenes": False}
