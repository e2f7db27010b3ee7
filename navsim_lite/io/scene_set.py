"""`SceneSet`: a directory of .mcap logs plus ``index.json`` naming the logs and the tokens of each split.

``index.json``::

    {"format": "navsim-lite-scene-set/1",
     "logs": {"town-000001": "train/town-000001.mcap", ...},      # paths relative to the directory
     "splits": {"train": ["town-000001.0015", ...], ...}}

A directory without ``index.json`` is still a scene set: every ``*.mcap`` under it, no splits.
"""

from __future__ import annotations

import json
import os
from collections import OrderedDict
from collections.abc import Iterable
from pathlib import Path

from navsim_lite.errors import InputError, SceneLogError
from navsim_lite.io.atomic import atomic_write
from navsim_lite.io.reader import LogFile
from navsim_lite.scene.log import parse_token
from navsim_lite.scene.scene import AgentInput, Scene

INDEX_FILE = "index.json"
INDEX_FORMAT = "navsim-lite-scene-set/1"
# Open logs kept for repeated scene reads: each holds its file handle, header and decoded map.
MAX_OPEN_LOGS = 8


def _check_unique(source: str, split: str, tokens: list[str]) -> None:
    """A token listed twice would be scored and averaged twice."""
    seen: set[str] = set()
    for token in tokens:
        if token in seen:
            raise SceneLogError(source, f"splits {split!r}", f"token {token!r} is listed twice")
        seen.add(token)


class SceneSet:
    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        if not self.root.is_dir():
            raise SceneLogError(str(self.root), "scene set", "directory does not exist")
        self._logs: dict[str, str] = {}
        self._splits: dict[str, list[str]] = {}
        self._tokens: dict[str, list[str]] = {}
        self._open: OrderedDict[str, LogFile] = OrderedDict()
        if self.index_path.is_file():
            self._load_index()
        else:
            self._scan()

    @classmethod
    def create(cls, root: str | os.PathLike) -> SceneSet:
        """An empty scene set at ``root`` (created if needed); `write_index` replaces any existing index."""
        Path(root).mkdir(parents=True, exist_ok=True)
        scene_set = cls.__new__(cls)
        scene_set.root = Path(root)
        scene_set._logs, scene_set._splits, scene_set._tokens = {}, {}, {}
        scene_set._open = OrderedDict()
        return scene_set

    @property
    def index_path(self) -> Path:
        return self.root / INDEX_FILE

    # ------------------------------------------------------------ building

    def add_log(self, log_name: str, path: str | os.PathLike) -> None:
        """Register the log ``log_name`` stored at ``path`` (inside the root; relative paths are from the root)."""
        path = Path(path)
        full = path if path.is_absolute() else self.root / path
        try:
            relative = full.resolve().relative_to(self.root.resolve())
        except ValueError:
            raise InputError(f"log {log_name!r}: {full} is not inside the scene set {self.root}") from None
        with LogFile(full) as log_file:
            if log_file.log_name != log_name:
                raise SceneLogError(
                    str(full), "metadata log_name", f"is {log_file.log_name!r}, expected {log_name!r}"
                )
            tokens = log_file.tokens()
        known = self._logs.get(log_name)
        if known is not None and known != relative.as_posix():
            raise InputError(f"log {log_name!r} is already in the scene set at {known}")
        self._logs[log_name] = relative.as_posix()
        self._tokens[log_name] = tokens

    def set_split(self, split: str, tokens: Iterable[str]) -> None:
        """Define ``split`` as ``tokens`` (in that order); every token must belong to a registered log."""
        tokens = list(tokens)
        _check_unique(str(self.root), split, tokens)
        for token in tokens:
            self._log_of(token)
        self._splits[split] = tokens

    def write_index(self) -> Path:
        """Write ``index.json`` atomically; logs and splits sorted by name, tokens in split order."""
        index = {
            "format": INDEX_FORMAT,
            "logs": dict(sorted(self._logs.items())),
            "splits": dict(sorted(self._splits.items())),
        }
        with atomic_write(self.index_path) as stream:
            stream.write((json.dumps(index, indent=1) + "\n").encode("utf-8"))
        return self.index_path

    # ------------------------------------------------------------ reading

    def logs(self) -> list[str]:
        return list(self._logs)

    def log_path(self, log_name: str) -> Path:
        relative = self._logs.get(log_name)
        if relative is None:
            raise SceneLogError(
                str(self.root), "logs", f"no log {log_name!r} in the scene set ({len(self._logs)} logs)"
            )
        return self.root / relative

    def splits(self) -> list[str]:
        return list(self._splits)

    def tokens(self, split: str | None = None) -> list[str]:
        """The tokens of ``split``, or of every log (log order, then time) when ``split`` is None."""
        if split is None:
            return [token for log_name in self._logs for token in self._log_tokens(log_name)]
        if split not in self._splits:
            raise InputError(
                f"scene set {self.root}: no split {split!r} (splits: {', '.join(self._splits) or 'none'})"
            )
        for token in self._splits[split]:  # the index may name a tick that is not one of its log's tokens
            log_name = self._log_of(token)
            if token not in self._log_tokens(log_name):
                raise SceneLogError(
                    str(self.index_path),
                    f"splits {split!r}",
                    f"{token!r} is not a scene token of log {log_name!r}",
                )
        return list(self._splits[split])

    def scene(self, token: str) -> Scene:
        return self._log_file(self._log_of(token)).scene(token)

    def agent_input(self, token: str) -> AgentInput:
        return self._log_file(self._log_of(token)).agent_input(token)

    def close(self) -> None:
        while self._open:
            self._open.popitem(last=False)[1].close()

    def __enter__(self) -> SceneSet:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------ internals

    def _log_of(self, token: str) -> str:
        try:
            log_name, _ = parse_token(token)
        except ValueError as error:
            raise SceneLogError(str(self.root), "token", str(error)) from None
        if log_name not in self._logs:
            raise SceneLogError(
                str(self.root), "token", f"{token!r}: log {log_name!r} is not in the scene set"
            )
        return log_name

    def _log_file(self, log_name: str) -> LogFile:
        log_file = self._open.pop(log_name, None)
        if log_file is None:
            log_file = LogFile(self.log_path(log_name))
        self._open[log_name] = log_file
        if len(self._open) > MAX_OPEN_LOGS:
            self._open.popitem(last=False)[1].close()
        return log_file

    def _log_tokens(self, log_name: str) -> list[str]:
        if log_name not in self._tokens:
            self._tokens[log_name] = self._log_file(log_name).tokens()
        return self._tokens[log_name]

    def _scan(self) -> None:
        for path in sorted(self.root.rglob("*.mcap")):
            with LogFile(path) as log_file:
                log_name = log_file.log_name
            if log_name in self._logs:
                raise SceneLogError(
                    str(path), "metadata log_name", f"log {log_name!r} is also in {self._logs[log_name]}"
                )
            self._logs[log_name] = path.relative_to(self.root).as_posix()

    def _load_index(self) -> None:
        source = str(self.index_path)
        try:
            index = json.loads(self.index_path.read_text(encoding="utf-8"))
        # ValueError: also integers of more than 4300 digits; RecursionError: nesting too deep
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
            raise SceneLogError(source, "index", f"cannot be read as JSON: {error}") from None
        if not isinstance(index, dict) or index.get("format") != INDEX_FORMAT:
            found = index.get("format") if isinstance(index, dict) else type(index).__name__
            raise SceneLogError(source, "format", f"{found!r}, expected {INDEX_FORMAT!r}")
        logs, splits = index.get("logs"), index.get("splits", {})
        if not isinstance(logs, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in logs.items()
        ):
            raise SceneLogError(source, "logs", "must map log names to relative paths")
        if not isinstance(splits, dict) or not all(
            isinstance(tokens, list) and all(isinstance(t, str) for t in tokens) for tokens in splits.values()
        ):
            raise SceneLogError(source, "splits", "must map split names to lists of tokens")
        for log_name, relative in logs.items():
            if Path(relative).is_absolute() or ".." in Path(relative).parts:
                raise SceneLogError(
                    source, f"logs {log_name!r}", f"path {relative!r} is not inside the scene set"
                )
        self._logs = dict(logs)
        for split, tokens in splits.items():
            _check_unique(source, split, tokens)
            for token in tokens:
                try:
                    log_name, _ = parse_token(token)
                except ValueError as error:
                    raise SceneLogError(source, f"splits {split!r}", str(error)) from None
                if log_name not in self._logs:
                    raise SceneLogError(
                        source, f"splits {split!r}", f"token {token!r}: log {log_name!r} is not in logs"
                    )
        self._splits = {split: list(tokens) for split, tokens in splits.items()}
