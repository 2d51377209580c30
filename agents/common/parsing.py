"""Parsing of command-line values, and of files, that more than one subcommand takes."""

from __future__ import annotations

import json
import math

from .errors import UsageError

__all__ = ["floats", "best_fixed_action"]


def floats(text: str, flag: str, sizes: tuple[int, ...]) -> tuple[float, ...]:
    """The numbers of a flag's text (comma- or space-separated), of one of the lengths ``sizes``.

    Raises:
        UsageError: a word that is no number, a count not in ``sizes``, NaN or inf.
    """
    try:
        values = tuple(float(x) for x in text.replace(",", " ").split())
    except ValueError:
        raise UsageError(f"{flag} takes numbers separated by commas, got {text!r}") from None
    if len(values) not in sizes or not all(math.isfinite(v) for v in values):
        raise UsageError(f"{flag} takes {' or '.join(map(str, sizes))} finite numbers, got {text!r}")
    return values


def best_fixed_action(path: str, where: str) -> list[float]:
    """The action of a BestFixed JSON (``jerkadm tune-fixed``), in the action space's [-1, 1] units.

    Raises:
        UsageError: the file cannot be read, or its action is not finite numbers in [-1, 1]
            (the message starts with ``where``).
    """
    try:
        with open(path) as fh:
            doc = json.load(fh)
        action = [float(x) for x in doc["action"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"{where}: not a BestFixed JSON with an action ({exc})") from None
    if not action or not all(math.isfinite(a) and -1.0 <= a <= 1.0 for a in action):
        raise UsageError(f"{where}: its action must be finite numbers in [-1, 1], got {action}")
    return action
