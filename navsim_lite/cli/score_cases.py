"""``navsim-lite score-cases``: score NAVSIM parity cases and write one JSON line per case."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import app


def _case_files(paths: list[Path]) -> list[Path]:
    from navsim_lite.errors import InputError

    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            files.extend(sorted(p for p in path.glob("*.json") if not p.name.endswith(".out.json")))
        elif path.is_file():
            files.append(path)
        else:
            raise InputError(f"{path}: no such case file or folder")
    if not files:
        raise InputError(f"no case files (*.json other than *.out.json) in {', '.join(map(str, paths))}")
    return files


@app.command("score-cases")
def score_cases_command(
    paths: list[Path] = typer.Argument(..., help="Case files or folders of cases (../shared/parity format)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write JSON lines here (default: stdout)."),
    profile: str = typer.Option("navsim-v1.1", help="Simulation profile: navsim-v1.1 or corrected."),
    check: bool = typer.Option(
        False,
        "--check",
        help="Compare with the official <case>.out.json beside each case and print max deltas.",
    ),
) -> None:
    """Score parity cases the way official NAVSIM v1.1 does and write NC, DAC, DDC, TTC, EP, C, PDMS and
    the 41 simulated states per case, with the key names of the official .out.json files."""
    import json
    import os
    import sys
    import tempfile

    from rich.console import Console
    from rich.markup import escape
    from rich.progress import track
    from rich.table import Table

    from navsim_lite.errors import InputError, NavsimLiteError
    from navsim_lite.scoring import case_deltas, score_case
    from navsim_lite.simulation import get_profile

    get_profile(profile)
    files = _case_files(paths)
    console = Console(
        stderr=True, width=max(Console(stderr=True).width, 130), markup=False
    )  # paths, case names
    lines: list[str] = []
    failures: list[str] = []
    table = Table(
        "case",
        "NC",
        "DAC",
        "EP",
        "TTC",
        "C",
        "DDC",
        "PDMS",
        "max |d| EP",
        "max |d| PDMS",
        "states m",
        "flags",
    )
    worst: dict[str, float] = {}
    for path in track(files, description="scoring cases", console=console, disable=len(files) < 5):
        try:
            try:
                case = json.loads(path.read_text())
            # ValueError: also integers of more than 4300 digits; RecursionError: nesting too deep
            except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
                raise InputError(
                    f"{path}: not a readable JSON case ({type(error).__name__}: {error})"
                ) from None
            if not isinstance(case, dict):
                raise InputError(f"{path}: holds a JSON {type(case).__name__}, expected a case object")
            record = score_case(case, str(path), profile)
        except NavsimLiteError as error:
            failures.append(str(error))
            lines.append(json.dumps({"source": str(path), "error": str(error)}))
            continue
        lines.append(json.dumps(record))
        if check:
            oracle_path = path.with_name(path.name[: -len(".json")] + ".out.json")
            if not oracle_path.exists():
                failures.append(f"{path}: --check: no {oracle_path.name} beside it")
                continue
            deltas = case_deltas(record, json.loads(oracle_path.read_text()))
            for key, value in deltas.items():
                if value >= worst.get(key, (-1.0, ""))[0]:
                    worst[key] = (value, record["case"])
            agent = record["agent"]
            table.add_row(
                record["case"],
                *(f"{agent[k]:g}" for k in ("no_at_fault_collisions", "drivable_area_compliance", "ego_progress",
                                            "time_to_collision_within_bound", "comfort", "driving_direction_compliance",
                                            "score")),
                f"{deltas['ego_progress']:.1e}", f"{deltas['score']:.1e}", f"{deltas['states']:.1e}",
                f"{int(deltas['flag_mismatches'])}",
            )  # fmt: skip
    text = "".join(line + "\n" for line in lines)
    if out is None:
        sys.stdout.write(text)
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        handle, temp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
        with os.fdopen(handle, "w") as stream:
            stream.write(text)
        os.replace(temp, out)
        console.print(f"wrote {len(lines)} line(s) to {out}")
    mismatches = 0
    if check:
        console.print(table)
        console.print("max over cases: " + ", ".join(f"{k} {v:.2e}" for k, (v, _) in sorted(worst.items())))
        mismatches = _print_verdicts(worst, console)
    if len(failures) == 1 and len(files) == 1:  # the one case's error is the one line
        raise InputError(failures[0])
    if failures:
        for failure in failures:
            console.print(
                f"[red]error[/red]: {escape(failure)}", markup=True, highlight=False, soft_wrap=True
            )
        raise InputError(f"{len(failures)} of {len(files)} case(s) failed")
    if mismatches:
        raise InputError(f"--check: {mismatches} tolerance(s) not met")


def _print_verdicts(worst: dict[str, tuple[float, str]], console) -> int:
    """One ``pass``/``FAIL`` line per parity tolerance (beside the table, off the JSON lines); returns how
    many failed."""
    from navsim_lite.scoring import PARITY_TOLERANCES

    failed = 0
    for label, tolerance, keys in PARITY_TOLERANCES:
        value, case = max((worst.get(key, (0.0, "")) for key in keys), key=lambda found: found[0])
        if value <= tolerance:
            console.print(f"pass  {label} (worst {value:.1e})", highlight=False)
        else:
            failed += 1
            console.print(f"FAIL  {label}: {value:.3g} in case {case}", highlight=False)
    return failed
