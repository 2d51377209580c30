"""A plant config: what ``jerkadm identify`` measured on a robot, as the env's keyword arguments.

``jerkadm identify`` writes one (JSON: ``version``, the measurements and their uncertainty,
``env_kwargs`` with the ``deadtime`` in s and the plant ``overrides``); ``jerkadm deploy``,
``reproduce`` and ``train --plant-config`` read it back (:func:`plant_randomization` centres the
env's draws on it). It lives with training, the lowest room that reads it.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

from jerkadm_env.tasks.task import DEADTIME_STEP

__all__ = [
    "PLANT_CONFIG_VERSION",
    "READ_PLANT_CONFIG_VERSIONS",
    "RANGE_SIGMAS",
    "PHYSICAL_BOUNDS",
    "write_plant_config",
    "load_plant_config",
    "read_plant_config",
    "plant_randomization",
]

#: Format of the plant config.
PLANT_CONFIG_VERSION = 2
#: Versions of the plant config this jerkadm reads (1: deadtime, noise and gravity; 2: servo and friction too).
READ_PLANT_CONFIG_VERSIONS = (1, 2)


def write_plant_config(path: str, doc: dict[str, Any]) -> str:
    """Write a plant config (JSON); returns the path."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=2)
    return path


def load_plant_config(path: str) -> dict[str, Any]:
    """A plant config of any version in READ_PLANT_CONFIG_VERSIONS (none recorded: 1), checked; UsageError for a bad file."""
    from ..common.errors import UsageError
    from .validate import check_file

    check_file(path, "plant config")
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
        kwargs = doc["env_kwargs"]
        version = doc.get("version", 1)
        uncertainty = doc.get("uncertainty", {})
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise UsageError(f"{path} is not a plant config from jerkadm identify (JSON with env_kwargs): {exc}") from None
    if version not in READ_PLANT_CONFIG_VERSIONS:
        raise UsageError(
            f"{path}: plant config version {version!r}; this jerkadm reads versions {list(READ_PLANT_CONFIG_VERSIONS)}"
        )
    unknown = set(kwargs) - {"deadtime", "overrides"}
    if unknown or not isinstance(kwargs.get("overrides", {}), dict):
        raise UsageError(f"{path}: env_kwargs holds {sorted(unknown)}; a plant config has deadtime and overrides")
    if not isinstance(uncertainty, dict) or not all(
        isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in uncertainty.values()
    ):
        raise UsageError(f"{path}: uncertainty must map fields to standard errors >= 0, got {uncertainty!r}")
    return doc


def read_plant_config(path: str) -> dict[str, Any]:
    """The ``env_kwargs`` of a plant config (``deadtime`` s, ``overrides``); UsageError for a bad file."""
    return load_plant_config(path)["env_kwargs"]


#: The range of each identified value in training: value +- this many standard errors.
RANGE_SIGMAS = 2.0
#: Physical bounds of the identified values, in their units: the ranges are clipped to them.
PHYSICAL_BOUNDS = {
    "deadtime": (0.0, math.inf),  # s
    "current_noise_std": (0.0, math.inf),  # A
    "gravity_scale": (0.0, math.inf),
    "servo_bandwidth": (1.0, math.inf),  # Hz
    "coulomb_scale": (0.0, math.inf),
    "viscous_scale": (0.0, math.inf),
}


def plant_randomization(doc: dict[str, Any]) -> dict[str, Any]:
    """The env kwargs that centre the env's draws on a plant config ``doc`` (:func:`load_plant_config`).

    Each value with a recorded uncertainty s becomes the range value +- RANGE_SIGMAS s, clipped to
    PHYSICAL_BOUNDS, in ``randomization``; the deadtime's is one-sided (identify reads it as the first
    RTDE cycle at or after it, so it lies up to one period T = RANGE_SIGMAS s below), on the DEADTIME_STEP
    grid. Values without one (a version-1 file) stay pinned, as ``deadtime`` and ``overrides``.
    """
    kwargs = doc["env_kwargs"]
    values = {**kwargs.get("overrides", {}), **({"deadtime": kwargs["deadtime"]} if "deadtime" in kwargs else {})}
    sigma = doc.get("uncertainty", {})
    ranges: dict[str, list[float]] = {}
    pinned: dict[str, float] = {}
    for name, value in values.items():
        if name not in sigma:
            pinned[name] = value
            continue
        bound_lo, bound_hi = PHYSICAL_BOUNDS.get(name, (-math.inf, math.inf))
        lo = min(max(value - RANGE_SIGMAS * sigma[name], bound_lo), bound_hi)
        hi = max(min(value + RANGE_SIGMAS * sigma[name], bound_hi), bound_lo)
        if name == "deadtime":  # read as the first RTDE cycle at or after it: within 2 sigma (= T) below
            lo = max(value - RANGE_SIGMAS * sigma[name] + DEADTIME_STEP, bound_lo)
            lo, hi = (round(round(x / DEADTIME_STEP) * DEADTIME_STEP, 9) for x in (lo, value))
        ranges[name] = [float(lo), float(hi)]
    out: dict[str, Any] = {}
    if "deadtime" in pinned:
        out["deadtime"] = pinned.pop("deadtime")
    if pinned:
        out["overrides"] = pinned
    if ranges:
        out["randomization"] = ranges
    return out
