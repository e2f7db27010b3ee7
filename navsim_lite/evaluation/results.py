"""The run folder: per-chunk part files while running, then ``scores.csv`` and ``summary.json``.

Every file is written to a temporary name and moved into place (`atomic_write_text`), so a killed run
leaves either a whole file or none. Floats are written with ``repr`` (shortest exact round trip), so the
same rows always give byte-identical files.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.evaluation import plan_metrics, statistics
from navsim_lite.metrics.epdms import COLUMNS as EPDMS_COLUMNS

# NAVSIM v1.1's CSV columns (pdm-score.md §5.1); DDC is reported with weight 0 in PDMS.
SUB_SCORES = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "driving_direction_compliance",
    "time_to_collision_within_bound",
    "ego_progress",
    "comfort",
)
SCORE_COLUMNS = ("token", "valid", *SUB_SCORES, "score")
# NAVSIM v2's columns (``eval --profile navsim-v2``), where ``score`` is EPDMS
V2_SUB_SCORES = EPDMS_COLUMNS
V2_SCORE_COLUMNS = ("token", "valid", *V2_SUB_SCORES, "score")
SHORT_NAMES = {  # NAVSIM's abbreviations, for tables and result lines
    "no_at_fault_collisions": "NC",
    "drivable_area_compliance": "DAC",
    "driving_direction_compliance": "DDC",
    "traffic_light_compliance": "TLC",
    "time_to_collision_within_bound": "TTC",
    "ego_progress": "EP",
    "comfort": "C",
    "lane_keeping": "LK",
    "history_comfort": "HC",
    "extended_comfort": "EC",
    "pdms": "PDMS",
    "epdms": "EPDMS",
}
ERROR_COLUMN = "error"  # why a row is invalid ("" when valid)

SCORES_FILE = "scores.csv"
SUMMARY_FILE = "summary.json"
PLANS_FILE = "plans.npz"  # the driven plan of every token the agent planned (for reports and recordings)
MANIFEST_FILE = "run.json"
PARTS_DIR = "parts"


def file_sha256(path: Path) -> str:
    """The sha256 of a file's bytes (weights, exported models): what identifies them whatever their path."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and `os.replace`, with the
    permissions a plain ``open`` would give (``mkstemp`` makes files private)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, payload: Any) -> None:
    atomic_write_text(path, json.dumps(payload, indent=2, sort_keys=False, allow_nan=False) + "\n")


def write_plans(path: Path, plans: Mapping[str, Sequence]) -> None:
    """``tokens (M,)`` and ``poses (M, N, 3)`` as a pickle-free .npz (plans of one run share N)."""
    tokens = sorted(plans)
    lengths = {len(plans[t]) for t in tokens}
    num_poses = max(lengths) if lengths else 0
    poses = np.full((len(tokens), num_poses, 3), np.nan)
    for i, token in enumerate(tokens):
        poses[i, : len(plans[token])] = plans[token]
    buffer = io.BytesIO()
    np.savez(buffer, tokens=np.array(tokens, dtype=str), poses=poses)
    atomic_write_bytes(path, buffer.getvalue())


def read_plans(path: Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        return {}
    with np.load(path, allow_pickle=False) as data:
        poses = data["poses"]
        return {str(t): poses[i][~np.isnan(poses[i]).any(axis=1)] for i, t in enumerate(data["tokens"])}


def invalid_row(token: str, message: str) -> dict[str, Any]:
    """A token that has no scores (its sub-score cells are written as ``nan``, whichever the profile)."""
    return {"token": token, "valid": False, "score": None, ERROR_COLUMN: message}


def is_v2(rows: Iterable[Mapping[str, Any]]) -> bool:
    """Whether the rows are EPDMS rows (NAVSIM v2's columns): only v2 scores traffic lights."""
    return any("traffic_light_compliance" in row for row in rows)


def score_columns(rows: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    return V2_SCORE_COLUMNS if is_v2(rows) else SCORE_COLUMNS


def metric_columns(rows: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """Summary name -> scores.csv column: the sub-scores, and ``pdms`` (v1.1) or ``epdms`` (v2) for
    ``score``."""
    if is_v2(rows):
        return {**{name: name for name in V2_SUB_SCORES}, "epdms": "score"}
    return METRIC_COLUMNS


def _cell(value: Any) -> str:
    if value is None:
        return "nan"
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def column_order(rows: Iterable[Mapping[str, Any]]) -> list[str]:
    """NAVSIM's columns first, then the scorer's explanation columns in order of first appearance, then
    ``error``."""
    leading = score_columns(rows)
    extra: dict[str, None] = {}
    for row in rows:
        for key in row:
            if key not in leading and key != ERROR_COLUMN:
                extra.setdefault(key, None)
    return [*leading, *extra, ERROR_COLUMN]


def scores_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    columns = column_order(rows)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(
            ["" if (c == ERROR_COLUMN and row.get(c) is None) else _cell(row.get(c)) for c in columns]
        )
    return buffer.getvalue()


def read_scores_csv(path: Path) -> list[dict[str, Any]]:
    """Rows of a scores.csv with numbers parsed back (``nan`` -> None, ``True``/``False`` -> bool)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such results file")
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        header = reader.fieldnames or []
        required = V2_SCORE_COLUMNS if "traffic_light_compliance" in header else SCORE_COLUMNS
        missing = [c for c in required if c not in header]
        if missing:
            raise InputError(f"{path}: column {missing[0]!r} is missing (not a navsim-lite scores.csv?)")
        rows = []
        for line, raw in enumerate(reader, start=2):
            row: dict[str, Any] = {}
            for key, text in raw.items():
                row[key] = _parse_cell(key, text, path, line)
            rows.append(row)
    return rows


def _parse_cell(key: str, text: str, path: Path, line: int) -> Any:
    if key == "token" or key == ERROR_COLUMN:
        return text
    if key == "valid":
        if text not in ("True", "False"):
            raise InputError(f"{path}: line {line}: valid is {text!r}, expected True or False")
        return text == "True"
    if text in ("nan", ""):
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def valid_values(rows: Sequence[Mapping[str, Any]], column: str) -> list[float]:
    """``column`` of the valid rows, skipping missing and NaN values (pdm-score.md §5.1)."""
    values = [float(r[column]) for r in rows if r.get("valid") and r.get(column) is not None]
    return [v for v in values if not math.isnan(v)]


def mean_of_valid(rows: Sequence[Mapping[str, Any]], column: str) -> float | None:
    """NAVSIM's aggregation: the mean over valid rows, skipping missing values (pdm-score.md §5.1)."""
    values = valid_values(rows, column)
    return math.fsum(values) / len(values) if values else None


METRIC_COLUMNS = {**{name: name for name in SUB_SCORES}, "pdms": "score"}  # summary name -> scores.csv column


def summarize(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``num_scenes``, ``num_failed``, ``metrics``: the mean of each sub-score and ``pdms`` (``epdms`` for
    v2 rows), the mean per-token score (not the score of the mean sub-scores, navsim#116), and
    ``confidence_intervals`` of those means; ``l2_m`` where the plans have L2 columns, ``modes`` where the
    agent has several."""
    metrics = {name: mean_of_valid(rows, column) for name, column in metric_columns(rows).items()}
    summary: dict[str, Any] = {
        "num_scenes": len(rows),
        "num_failed": sum(1 for r in rows if not r.get("valid")),
        "metrics": metrics,
        "confidence_intervals": confidence_intervals(rows),
    }
    l2 = {column.removeprefix("l2_"): mean_of_valid(rows, column) for column in plan_metrics.L2_COLUMNS}
    if any(value is not None for value in l2.values()):
        summary["l2_m"] = l2
    modes = mode_summary(rows)
    if modes is not None:
        summary["modes"] = modes
    return summary


def confidence_intervals(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The bootstrap interval ``[low, high]`` over valid tokens of every mean in ``metrics``, and the
    bootstrap's settings (`navsim_lite.evaluation.statistics`)."""
    intervals = {
        name: statistics.bootstrap_interval(valid_values(rows, column))
        for name, column in metric_columns(rows).items()
    }
    return {
        **statistics.bootstrap_settings(),
        "metrics": {name: None if ci is None else list(ci) for name, ci in intervals.items()},
    }


def mode_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """Means over the valid tokens with modes: the driven plan's PDMS, the best mode's (oracle), the mean
    mode's, how often the driven plan is the best, the modes' endpoint spread; None without modes."""
    moded = [r for r in rows if r.get("valid") and plan_metrics.has_modes(r)]
    if not moded:
        return None
    counts = sorted({int(r[plan_metrics.NUM_MODES]) for r in moded})
    return {
        "k": counts[0] if len(counts) == 1 else counts,
        "num_tokens": len(moded),
        "driven_pdms": mean_of_valid(moded, "score"),
        "oracle_pdms": mean_of_valid(moded, plan_metrics.ORACLE_SCORE),
        "mean_pdms": mean_of_valid(moded, plan_metrics.MEAN_MODE_SCORE),
        "driven_is_best_rate": mean_of_valid(moded, plan_metrics.DRIVEN_IS_BEST),
        "diversity_m": mean_of_valid(moded, plan_metrics.MODE_DIVERSITY_M),
    }


def read_json(path: Path) -> Any:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as error:
        raise InputError(f"{path}: cannot be read ({error.strerror or error})") from None
    # ValueError: also integers of more than 4300 digits; RecursionError: nesting too deep
    except (ValueError, UnicodeDecodeError, RecursionError) as error:
        raise InputError(f"{path}: not valid JSON ({type(error).__name__}: {error})") from None


def read_json_object(path: Path, required: Mapping[str, type | tuple[type, ...]] = {}) -> dict[str, Any]:
    """`read_json` of a file that must hold an object with ``required`` keys of the given types."""
    payload = read_json(path)
    if not isinstance(payload, dict):
        raise InputError(f"{path}: holds a JSON {type(payload).__name__}, expected an object")
    for key, kind in required.items():
        if not isinstance(payload.get(key), kind):
            raise InputError(
                f"{path}: field {key!r} is {_short_repr(payload.get(key))}, expected {_type_names(kind)}"
            )
    return payload


def _short_repr(value: Any) -> str:
    text = repr(value)
    return text if len(text) < 60 else text[:57] + "..."


def _type_names(kind: type | tuple[type, ...]) -> str:
    return " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
