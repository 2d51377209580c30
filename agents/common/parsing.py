"""Parsing of command-line values that more than one subcommand takes."""

from __future__ import annotations

import math

from .errors import UsageError

__all__ = ["floats"]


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
