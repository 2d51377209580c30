"""A plant config: what ``jerkadm identify`` measured on a robot, as the env's keyword arguments.

``jerkadm identify`` writes one (JSON: ``version``, the measurements, ``env_kwargs`` with the
``deadtime`` in s and the plant ``overrides``); ``jerkadm deploy``, ``reproduce`` and training read
its ``env_kwargs`` back.
"""

from __future__ import annotations

import json
import os
from typing import Any

__all__ = ["PLANT_CONFIG_VERSION", "write_plant_config", "read_plant_config"]

#: Format of the plant config.
PLANT_CONFIG_VERSION = 1


def write_plant_config(path: str, doc: dict[str, Any]) -> str:
    """Write a plant config (JSON); returns the path."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=2)
    return path


def read_plant_config(path: str) -> dict[str, Any]:
    """The ``env_kwargs`` of a plant config (``deadtime`` s, ``overrides``); UsageError for a bad file."""
    from ..common.errors import UsageError
    from ..training.validate import check_file

    check_file(path, "plant config")
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
        kwargs = doc["env_kwargs"]
    except (ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"{path} is not a plant config from jerkadm identify (JSON with env_kwargs): {exc}") from None
    unknown = set(kwargs) - {"deadtime", "overrides"}
    if unknown or not isinstance(kwargs.get("overrides", {}), dict):
        raise UsageError(f"{path}: env_kwargs holds {sorted(unknown)}; a plant config has deadtime and overrides")
    return kwargs
