"""The canonical splits: the synthetic train, val and test splits that the shipped agents were trained and
scored on, regenerated on any machine and checked against what the package says they are.

Each split has a manifest, ``canonical/<split>.json``, frozen at release time (``navsim-lite scenes
freeze``) from the scene set the published results came from: the generator and SUMO versions, each log's
content digest (`navsim_lite.io.fingerprint`), the split's tokens (val and test are filtered, navtest-like)
and the split's fingerprint. The first use of a split generates its logs into the user's cache
(``canonical-v<generator version>``, beside the bundled mini scenes), resumably (logs already written are
kept) and under a lock, then compares their digests with the manifest's. Logs that differ (another SUMO
or numpy build) make the split *custom*: it is used, with a warning that names the logs, and the runs on it
record ``split_canonical: false`` so that they are never ranked with canonical ones.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

from navsim_lite.errors import InputError

CANONICAL_SPLITS = ("train", "val", "test")
MANIFEST_DIR = Path(__file__).resolve().parent / "canonical"
UNFILTERED_SUFFIX = "_unfiltered"


@dataclass(frozen=True)
class Manifest:
    split: str
    generator_version: str
    sumo_version: str
    logs: dict[str, str]  # log name -> content digest
    tokens: list[str] | None  # the split's tokens in index order; None: every token of the logs (train)
    fingerprint: str  # `split_fingerprint` of the tokens and logs

    @classmethod
    def read(cls, path: Path) -> Manifest:
        try:
            values = json.loads(path.read_text())
            return cls(**{name: values[name] for name in cls.__dataclass_fields__})
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise InputError(
                f"{path}: not a canonical split manifest ({type(error).__name__}: {error})"
            ) from None


@dataclass(frozen=True)
class SplitCheck:
    """What the first use of a canonical split found: written beside the index as ``<split>.check.json``."""

    split: str
    canonical: bool
    fingerprint: str
    differing_logs: list[str]


def manifest_path(split: str) -> Path:
    return MANIFEST_DIR / f"{split}.json"


def load_manifest(split: str) -> Manifest | None:
    """The shipped manifest of ``split``; None for a split that has none (mini, real data, custom ones)."""
    path = manifest_path(split)
    return Manifest.read(path) if split in CANONICAL_SPLITS and path.is_file() else None


def is_canonical(split: str | None, fingerprint: str | None) -> bool:
    """Whether tokens with ``fingerprint`` are the canonical ``split`` (whatever folder they were read from)."""
    manifest = None if split is None or fingerprint is None else load_manifest(split)
    return manifest is not None and manifest.fingerprint == fingerprint


def canonical_root() -> Path:
    from navsim_lite.scenes.default import cache_dir
    from navsim_lite.scenes.synthetic.version import GENERATOR_VERSION

    return cache_dir() / f"canonical-v{GENERATOR_VERSION}"


def canonical_scene_dir(split: str, workers: int | None = None) -> Path:
    """The scene folder holding canonical ``split`` (generated with progress bars on first use)."""
    from navsim_lite.evaluation.pool import usable_cpus

    if split not in CANONICAL_SPLITS:
        raise InputError(
            f"--split {split!r}: the canonical splits are {', '.join(CANONICAL_SPLITS)} (and mini)"
        )
    root = canonical_root()
    if _check_path(root, split).is_file():
        return root
    manifest = load_manifest(split)
    if manifest is None:
        raise InputError(
            f"the package has no manifest of the canonical {split} split ({manifest_path(split)})"
        )
    root.mkdir(parents=True, exist_ok=True)
    with _locked(root / ".lock"):
        if not _check_path(root, split).is_file():  # another process may have finished it meanwhile
            _warn_if_custom(_generate(root, manifest, workers or usable_cpus()))
    return root


def split_check(root: Path, split: str) -> SplitCheck | None:
    path = _check_path(root, split)
    return SplitCheck(**json.loads(path.read_text())) if path.is_file() else None


def _check_path(root: Path, split: str) -> Path:
    return root / f"{split}.check.json"


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    import fcntl

    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _generate(root: Path, manifest: Manifest, workers: int) -> SplitCheck:
    from rich.console import Console

    from navsim_lite.errors import NavsimLiteError
    from navsim_lite.io import SceneSet
    from navsim_lite.io.atomic import atomic_write
    from navsim_lite.io.fingerprint import log_content_digest, split_fingerprint
    from navsim_lite.scenes.splits import generate_split_with_progress

    console = Console(stderr=True)
    console.print(
        f"first use of the canonical {manifest.split} split: generating its {len(manifest.logs)} logs into "
        f"{root} (once; later runs reuse them)",
        markup=False,
        highlight=False,
    )
    results, _ = generate_split_with_progress(
        manifest.split, root, num_logs=len(manifest.logs), workers=workers, console=console
    )
    failed = [r.error for r in results if r.error]
    if failed:
        raise NavsimLiteError(f"canonical {manifest.split} split: {failed[0]}")
    generated = {r.name for r in results}
    if generated != set(manifest.logs):
        raise NavsimLiteError(
            f"canonical {manifest.split} split: generated logs {sorted(generated - set(manifest.logs))[:3]} "
            f"are not the manifest's {sorted(set(manifest.logs) - generated)[:3]} ({manifest_path(manifest.split)})"
        )
    with SceneSet(root) as scene_set:
        every_token = scene_set.tokens(manifest.split)
        tokens = every_token if manifest.tokens is None else manifest.tokens
        if tokens != every_token:
            scene_set.set_split(manifest.split + UNFILTERED_SUFFIX, every_token)
        scene_set.set_split(manifest.split, tokens)
        scene_set.write_index()
        differing = sorted(
            name
            for name, digest in manifest.logs.items()
            if log_content_digest(scene_set.log_path(name)) != digest
        )
        fingerprint = split_fingerprint(scene_set, tokens)
    check = SplitCheck(
        manifest.split, not differing and fingerprint == manifest.fingerprint, fingerprint, differing
    )
    with atomic_write(_check_path(root, manifest.split)) as stream:
        stream.write(json.dumps(asdict(check), indent=1).encode())
    return check


def _warn_if_custom(check: SplitCheck) -> None:
    if check.canonical:
        return
    from rich.console import Console

    from navsim_lite.scenes.synthetic.version import sumo_version

    manifest = load_manifest(check.split)
    if check.differing_logs:
        what = (
            f"{len(check.differing_logs)} of {len(manifest.logs)} logs differ from the manifest's (first: "
            f"{', '.join(check.differing_logs[:3])})"
        )
    else:
        what = "its tokens are not the manifest's"
    Console(stderr=True).print(
        f"warning: the {check.split} split generated here is custom, not canonical: {what}; this machine "
        f"has SUMO {sumo_version()}, the manifest was made with {manifest.sumo_version}. Its results are "
        "labelled custom and not ranked with canonical ones.",
        markup=False,
        highlight=False,
    )


def freeze_manifest(scene_dir: Path, split: str) -> Manifest:
    """The manifest of ``split`` of the scene set in ``scene_dir`` (release time: the set the published
    results were made on); `write_manifest` puts it into the package."""
    from navsim_lite.io import SceneSet
    from navsim_lite.io.fingerprint import log_content_digest, split_fingerprint
    from navsim_lite.scene.log import parse_token
    from navsim_lite.scenes.synthetic.version import GENERATOR_VERSION, sumo_version

    if split not in CANONICAL_SPLITS:
        raise InputError(f"--split {split!r}: the canonical splits are {', '.join(CANONICAL_SPLITS)}")
    with SceneSet(scene_dir) as scene_set:
        tokens = scene_set.tokens(split)
        # every log of the generated split, also any that the filter left no token of
        unfiltered = split + UNFILTERED_SUFFIX
        every = scene_set.tokens(unfiltered) if unfiltered in scene_set.splits() else tokens
        logs = sorted({parse_token(token)[0] for token in every})
        return Manifest(
            split=split,
            generator_version=GENERATOR_VERSION,
            sumo_version=sumo_version(),
            logs={name: log_content_digest(scene_set.log_path(name)) for name in logs},
            tokens=None if tokens == every else list(tokens),
            fingerprint=split_fingerprint(scene_set, tokens),
        )


def write_manifest(manifest: Manifest, path: Path | None = None) -> Path:
    from navsim_lite.io.atomic import atomic_write

    path = manifest_path(manifest.split) if path is None else path
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as stream:
        stream.write((json.dumps(asdict(manifest), indent=1) + "\n").encode())
    return path
