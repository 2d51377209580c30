"""The ``jerkadm`` command line: :func:`main` dispatches to one subcommand (:mod:`.main`).

``agents.cli:main`` is the console script of pyproject.toml; ``python -m agents.cli`` runs it too.
"""

from .main import build_parser, main

__all__ = ["main", "build_parser"]
