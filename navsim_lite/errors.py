"""Errors that the CLI prints as one line (no traceback) and exits non-zero on."""

from __future__ import annotations


class NavsimLiteError(Exception):
    """Base class of every error a user can cause with bad input."""


class SceneLogError(NavsimLiteError):
    """A scene log (file or in-memory `Log`) is malformed.

    The message always names the file (or log), the channel or field, and what is wrong.
    """

    def __init__(self, source: str, where: str, problem: str):
        self.source = str(source)
        self.where = where
        self.problem = problem
        super().__init__(f"{self.source}: {where}: {problem}")


class InputError(NavsimLiteError):
    """Bad user input other than a scene log: a plan, a case file, a command-line value."""


class Interrupted(NavsimLiteError):
    """The user stopped a long run (Ctrl-C); the message says what was saved. ``out_dir`` is the run
    folder that ``--resume`` continues, where there is one."""

    def __init__(self, message: str, out_dir=None):
        self.out_dir = out_dir
        super().__init__(message)
