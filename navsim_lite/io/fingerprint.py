"""Fingerprints of scene logs and splits: digests of what the logs say (`LogFile.content_digest`), so
that two machines that generated or imported the same scenes get the same fingerprint whatever their
compressor's build, and a split generated differently is told apart from the canonical one."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence

from navsim_lite.scene.log import parse_token

_digests: dict[tuple, str] = {}


def log_content_digest(path: str | os.PathLike) -> str:
    """`LogFile.content_digest` of the log at ``path``, remembered per (path, size, mtime) in this process."""
    from navsim_lite.io.reader import LogFile

    stat = os.stat(path)
    key = (os.path.abspath(path), stat.st_size, stat.st_mtime_ns)
    digest = _digests.get(key)
    if digest is None:
        with LogFile(path) as log_file:
            digest = _digests[key] = log_file.content_digest()
    return digest


def split_fingerprint(source, tokens: Sequence[str]) -> str:
    """A digest of the sorted ``tokens`` and of the content digests of the logs they come from
    (``source.log_path(name)`` gives a log's file)."""
    digest = hashlib.blake2b(digest_size=16)
    ordered = sorted(tokens)
    digest.update("\n".join(ordered).encode())
    for log_name in sorted({parse_token(token)[0] for token in ordered}):
        digest.update(f"\n{log_name} {log_content_digest(source.log_path(log_name))}".encode())
    return digest.hexdigest()
