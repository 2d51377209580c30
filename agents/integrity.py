"""Old path of the SHA-256 checks, kept for users and the README: thin re-exports.

The checks live in :mod:`agents.training.integrity`; :func:`load_shipped` lives beside
``load_run`` in :mod:`agents.training.runs` and is imported from there on first use, so that
importing this module stays as light as before (no Gymnasium, no torch)::

    from agents.integrity import load_shipped

    policy = load_shipped("models/ppo_pole")
"""

from __future__ import annotations

from typing import Any

from .training.integrity import (
    CHUNK,
    MANIFEST_NAME,
    MODEL_SUFFIXES,
    RUN_MODEL_FILES,
    IntegrityError,
    file_sha256,
    load_verified,
    read_manifest,
    sha256_hex,
    verified_reader,
    write_manifest,
)

__all__ = [
    "CHUNK",
    "MANIFEST_NAME",
    "MODEL_SUFFIXES",
    "RUN_MODEL_FILES",
    "IntegrityError",
    "file_sha256",
    "load_shipped",  # noqa: F822  (module __getattr__)
    "load_verified",
    "read_manifest",
    "sha256_hex",
    "verified_reader",
    "write_manifest",
]


def __getattr__(name: str) -> Any:
    if name == "load_shipped":
        from .training.runs import load_shipped

        return load_shipped
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
