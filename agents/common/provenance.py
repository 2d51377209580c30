"""Where a run or a result came from: the commit of the code that made it."""

from __future__ import annotations

import os
import subprocess

__all__ = ["git_commit"]

#: Seconds that ``git rev-parse`` may take before the commit is reported as unknown.
GIT_TIMEOUT_S = 10


def git_commit() -> str:
    """The checkout's HEAD commit (40 hex digits), or ``"unknown"`` outside a git checkout."""
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        return (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=GIT_TIMEOUT_S
            ).stdout.strip()
            or "unknown"
        )
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
