"""``navsim-lite`` command line. Each command module attaches its commands to the apps in
`navsim_lite.cli.app` and imports its heavy dependencies inside the command functions, so that
``navsim-lite --help`` stays fast.

`main` is the CLI's one edge for errors: a usage error prints click's usage message and exits 2, a user
error (`NavsimLiteError`) one line and 1, Ctrl-C one line and 130, and anything else one ``error:`` line
and 1; ``--debug`` anywhere on the command line shows the traceback instead."""

from __future__ import annotations

import importlib
import shlex
import sys

from navsim_lite.errors import Interrupted, NavsimLiteError

COMMAND_MODULES = (
    "navsim_lite.cli.scenes_generate",  # scenes generate / list / info / plot
    "navsim_lite.cli.scenes_import",  # scenes import / real
    "navsim_lite.cli.scenes_render",  # scenes render
    "navsim_lite.cli.score_cases",  # score-cases
    "navsim_lite.cli.scenes_export",  # scenes export-cases
    "navsim_lite.cli.cache",  # cache build, filter
    "navsim_lite.cli.features",  # features build
    "navsim_lite.cli.evaluate",  # eval, train, agents
    "navsim_lite.cli.export",  # export
    "navsim_lite.cli.report",  # report table
    "navsim_lite.cli.viz",  # viz
)
DEBUG_FLAG = "--debug"
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


def build_app():
    from navsim_lite.cli.app import app

    for module in COMMAND_MODULES:
        importlib.import_module(module)
    return app


def main(argv: list[str] | None = None) -> int:
    """Entry point: returns the exit status (see the module docstring)."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = DEBUG_FLAG in args
    args = [arg for arg in args if arg != DEBUG_FLAG]
    try:
        return _run(args)
    except Exception as error:
        if debug:
            raise
        print(f"error: {_one_line(error)}", file=sys.stderr)
        return 1


def _run(args: list[str]) -> int:
    # The installed typer raises the exceptions of the click it vendors (typer._click), others click's
    # own: usage errors and aborts are recognised by the classes of both.
    usage_errors, aborts = _click_exception_classes()
    app = build_app()
    try:
        status = app(args=args, standalone_mode=False)
    except Interrupted as error:
        print(f"interrupted: {error}{_resume_hint(args, error)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except NavsimLiteError as error:
        print(f"error: {_one_line(error)}", file=sys.stderr)
        return 1
    except SystemExit as exit_:
        return _exit_status(exit_.code)
    except usage_errors as error:
        error.show()
        return int(getattr(error, "exit_code", EXIT_USAGE))
    except aborts:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        status = EXIT_INTERRUPTED
    if status == EXIT_INTERRUPTED:  # typer turns Ctrl-C outside a run into a silent Exit(130)
        print("interrupted", file=sys.stderr)
    return _exit_status(status)  # with standalone_mode=False, typer.Exit(N) comes back as N


def _click_exception_classes() -> tuple[tuple[type, ...], tuple[type, ...]]:
    usage_errors, aborts = [], []
    for module_name in ("typer._click.exceptions", "typer.exceptions", "click.exceptions"):
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        usage_errors += [module.ClickException] if hasattr(module, "ClickException") else []
        aborts += [module.Abort] if hasattr(module, "Abort") else []
    return tuple(usage_errors), tuple(aborts)


def _exit_status(code) -> int:
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)  # sys.exit("message") means failure, as in Python itself
    return 1


def _one_line(error: BaseException) -> str:
    """The error's message on one line; its type where the message alone would not say what happened."""
    text = " ".join(str(error).split())
    if isinstance(error, NavsimLiteError):
        return text
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _resume_hint(args: list[str], error: Interrupted) -> str:
    """The command that continues an interrupted run: the same arguments, its --out and --resume."""
    if error.out_dir is None:
        return ""
    continued = list(args)
    if not any(arg == "--out" or arg.startswith("--out=") for arg in continued):
        continued += ["--out", str(error.out_dir)]
    if "--resume" not in continued:
        continued.append("--resume")
    return f"; continue with: navsim-lite {shlex.join(continued)}"


if __name__ == "__main__":
    sys.exit(main())
