"""``navsim-lite`` command line. Each command module attaches its commands to the apps in
`navsim_lite.cli.app` and imports its heavy dependencies inside the command functions, so that
``navsim-lite --help`` stays fast."""

from __future__ import annotations

import importlib
import sys

from navsim_lite.errors import NavsimLiteError

COMMAND_MODULES = (
    "navsim_lite.cli.scenes_generate",  # scenes generate / list / info / plot
    "navsim_lite.cli.scenes_import",  # scenes import / real
    "navsim_lite.cli.scenes_render",  # scenes render
    "navsim_lite.cli.score_cases",  # score-cases
    "navsim_lite.cli.cache",  # cache build, filter
    "navsim_lite.cli.features",  # features build
    "navsim_lite.cli.evaluate",  # eval, train, agents
    "navsim_lite.cli.report",  # report table
)


def build_app():
    from navsim_lite.cli.app import app

    for module in COMMAND_MODULES:
        importlib.import_module(module)
    return app


def main(argv: list[str] | None = None) -> int:
    """Entry point: user errors print as one line on stderr and exit 1, without a traceback."""
    app = build_app()
    try:
        app(args=argv, standalone_mode=False)
    except NavsimLiteError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except SystemExit as exit_:
        return int(exit_.code or 0)
    except Exception as error:  # click's usage errors come through here with standalone_mode=False
        import click

        if isinstance(error, click.exceptions.ClickException):
            error.show()
            return error.exit_code
        if isinstance(error, click.exceptions.Abort):
            print("aborted", file=sys.stderr)
            return 130
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
