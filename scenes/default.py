"""The bundled default scenes: a small mini split generated deterministically on first use into the
user's cache (``$NAVSIM_LITE_CACHE`` or ``~/.cache/navsim-lite``), so that commands work on a fresh
machine without arguments."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

DEFAULT_SPLIT = "mini"


def cache_dir() -> Path:
    return Path(os.environ.get("NAVSIM_LITE_CACHE") or Path.home() / ".cache" / "navsim-lite")


def default_scene_dir(workers: int = 1) -> Path:
    """The default scene set (generated on first call, then reused); its split is ``mini``."""
    from navsim_lite.scenes.synthetic.version import GENERATOR_VERSION

    target = cache_dir() / f"default-scenes-v{GENERATOR_VERSION}"
    if (target / "index.json").is_file():
        return target
    from navsim_lite.scenes.splits import generate_split

    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".default-scenes-", dir=target.parent))
    try:
        results = generate_split(DEFAULT_SPLIT, staging, workers=workers)
        failed = [r.error for r in results if r.error]
        if failed:
            from navsim_lite.errors import NavsimLiteError

            raise NavsimLiteError(f"default scenes: {failed[0]}")
        try:
            os.replace(staging, target)  # atomic: a concurrent first use either wins or finds it done
        except OSError:
            if not (target / "index.json").is_file():
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target
