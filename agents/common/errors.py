"""User mistakes on the command line: one line on stderr, exit code 2.

Every ``jerkadm`` subcommand checks what the user gave it (files, env ids,
env kwargs, storage URLs) before any work starts and raises
:class:`UsageError` with a message that says what is wrong and how to fix
it. :func:`agents.cli.main` prints it as ``jerkadm <subcommand>: error:
<message>`` and returns :data:`USAGE_EXIT`; with ``--debug`` it re-raises,
traceback included. Anything else that goes wrong is a bug and keeps its
traceback.
"""

from __future__ import annotations

import argparse
from typing import NoReturn

__all__ = ["UsageError", "CliParser", "USAGE_EXIT", "DEBUG_FLAG", "positive_int", "check_storage", "one_line"]

#: Exit status of a usage error (argparse's, too).
USAGE_EXIT = 2
#: Shows the traceback of a usage error; accepted anywhere on the command line.
DEBUG_FLAG = "--debug"
#: Exceptions of the file system that are the user's to fix (a path that does
#: not exist, cannot be read or written). Other OSErrors (a broken pipe, a
#: reset connection) are not a user's mistake and keep their traceback.
USER_OS_ERRORS = (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError, FileExistsError)
#: What to install for a PostgreSQL storage URL (the extra that brings a driver).
POSTGRES_EXTRA = 'pip install "jerkadm[distributed]"'


class UsageError(Exception):
    """A mistake in what the user asked for; the message says how to fix it."""


class CliParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are :class:`UsageError` (one line, exit 2), not a usage dump."""

    def error(self, message: str) -> NoReturn:
        """Raise :class:`UsageError` with ``message`` and where to find help (instead of exiting with usage)."""
        raise UsageError(f"{message} (see '{self.prog} --help')")


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def one_line(exc: BaseException) -> str:
    """The exception as one line: its message with white space folded (the type when it has none)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, USER_OS_ERRORS) and getattr(exc, "filename", None) and exc.strerror:
        text = f"{exc.strerror}: {exc.filename}"
    return text or type(exc).__name__


def check_storage(url: str | None) -> None:
    """Check that an Optuna storage URL parses and that its database driver imports.

    Run before Optuna touches the URL: Optuna reports a missing driver as
    "Failed to import DB access module" inside a traceback.

    Raises:
        UsageError: for a URL SQLAlchemy cannot parse, an unknown database,
            or a missing driver (for PostgreSQL: which extra to install).
    """
    if not url:
        return
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError

    try:
        parsed = make_url(url)
    except ArgumentError:
        raise UsageError(f"--storage {url!r} is not a database URL (e.g. sqlite:///best_fixed.db)") from None
    try:
        parsed.get_dialect().import_dbapi()
    except NoSuchModuleError:
        raise UsageError(f"--storage: SQLAlchemy knows no database {parsed.drivername!r}") from None
    except ImportError as exc:
        where = parsed.render_as_string(hide_password=True)
        module = getattr(exc, "name", None) or parsed.get_driver_name()
        fix = POSTGRES_EXTRA if parsed.get_backend_name() == "postgresql" else f"install the driver {module!r}"
        raise UsageError(
            f"the storage {where} needs the database driver {module!r}, which is not installed: {fix}"
        ) from None
