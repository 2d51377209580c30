"""SHA-256 checks for model files before they are unpickled.

A run directory holds pickles: SB3's ``model.zip`` is read with
cloudpickle and ``vecnormalize.pkl`` is a pickle, so loading one runs
whatever code its author put in it. A model shipped with jerkadm is loaded
only after its bytes match a SHA-256 recorded in the repository; a file
that does not match is never unpickled.

The record is a ``SHA256SUMS`` file in the format of ``sha256sum`` (one
``<64 hex digits>  <path>`` a line, paths relative to the file's
directory), so ``sha256sum -c SHA256SUMS`` checks it too::

    from agents.integrity import load_shipped  # (agents.training.runs.load_shipped)

    policy = load_shipped("models/ppo_pole")  # load_run with models/ppo_pole/SHA256SUMS checked

A manifest that travels with the files it describes protects against a
damaged or swapped file, not against its author: for a run from someone
else, get the hashes from a source you trust.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Iterable, Mapping

from ..common.errors import UsageError
from .config import RUN_CONFIG, RUN_MODEL, RUN_VECNORMALIZE

__all__ = [
    "IntegrityError",
    "sha256_hex",
    "file_sha256",
    "load_verified",
    "read_manifest",
    "write_manifest",
    "MANIFEST_NAME",
    "RUN_MODEL_FILES",
    "MODEL_SUFFIXES",
]

#: File name of a directory's hash record.
MANIFEST_NAME = "SHA256SUMS"
#: The files of a training run that are loaded (and so must be recorded).
RUN_MODEL_FILES = (RUN_CONFIG, RUN_MODEL, RUN_VECNORMALIZE)
#: Endings of files that are unpickled when loaded (a shipped one needs a record).
MODEL_SUFFIXES = (".zip", ".pkl", ".pickle", ".pt", ".pth")
#: Bytes read at a time while hashing a file.
CHUNK = 1 << 20
_LINE = re.compile(r"^([0-9a-fA-F]{64}) [ *](.+)$")


class IntegrityError(UsageError):
    """A file's SHA-256 does not match its record, or it has no record."""


def sha256_hex(data: bytes) -> str:
    """SHA-256 of ``data``, 64 lowercase hex digits."""
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: str) -> str:
    """SHA-256 of the file at ``path``, 64 lowercase hex digits."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


def load_verified(path: str, sha256: str) -> bytes:
    """The bytes of ``path``, once their SHA-256 equals ``sha256``.

    Hash and use the same bytes (read once), so the file cannot change
    between the check and the load.

    Raises:
        IntegrityError: on a mismatch, naming the file and both hashes.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    got = sha256_hex(data)
    if got != sha256.strip().lower():
        raise IntegrityError(
            f"{path}: SHA-256 {got} does not match the recorded {sha256.strip().lower()}; not loading it"
        )
    return data


def read_manifest(path: str) -> dict[str, str]:
    """A ``SHA256SUMS`` file as {path relative to its directory: hex SHA-256}.

    Raises:
        IntegrityError: for a line that is not ``<64 hex>  <path>``.
    """
    record: dict[str, str] = {}
    with open(path, encoding="utf-8") as fh:
        for number, line in enumerate(fh, 1):
            if not line.strip():
                continue
            match = _LINE.match(line.rstrip("\n"))
            if match is None:
                raise IntegrityError(f"{path}:{number}: not a sha256sum line ('<64 hex digits>  <file>')")
            record[os.path.normpath(match.group(2))] = match.group(1).lower()
    return record


def write_manifest(directory: str, names: Iterable[str] | None = None) -> str:
    """Record the SHA-256 of ``names`` (default: the run files of :data:`RUN_MODEL_FILES` present) in ``directory/SHA256SUMS``.

    Returns the manifest's path.
    """
    if names is None:
        names = [n for n in RUN_MODEL_FILES if os.path.isfile(os.path.join(directory, n))]
    path = os.path.join(directory, MANIFEST_NAME)
    with open(path, "w", encoding="utf-8") as fh:
        for name in sorted(names):
            fh.write(f"{file_sha256(os.path.join(directory, name))}  {name}\n")
    return path


def verified_reader(directory: str, sha256: Mapping[str, str] | None):
    """A function name -> bytes for files of ``directory``: checked against ``sha256`` when given.

    With a record, a file it does not list raises IntegrityError: an
    unrecorded pickle is as untrusted as a changed one.
    """

    def read(name: str) -> bytes:
        path = os.path.join(directory, name)
        if sha256 is None:
            with open(path, "rb") as fh:
                return fh.read()
        key = os.path.normpath(name)
        if key not in sha256:
            raise IntegrityError(f"{path} has no recorded SHA-256; not loading it")
        return load_verified(path, sha256[key])

    return read
