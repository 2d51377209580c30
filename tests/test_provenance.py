"""What a result file records of where it came from: the commit, the CPU and the library versions."""

from __future__ import annotations

import pathlib
import re

import mujoco
import numpy as np

from agents.common.provenance import environment, git_commit


def test_environment_names_the_installed_libraries_and_the_cpu():
    env = environment()
    assert env["packages"]["mujoco"] == mujoco.__version__
    assert env["packages"]["numpy"] == np.__version__
    assert env["packages"]["torch"] is not None and env["cores"] >= 1
    assert isinstance(env["cpu"], str) and env["cpu"]


def test_git_commit_is_the_checkouts_head():
    root = pathlib.Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        assert git_commit() == "unknown" or re.fullmatch(r"[0-9a-f]{40}", git_commit())
        return
    head = (root / ".git" / "HEAD").read_text().strip()
    ref = root / ".git" / head.removeprefix("ref: ") if head.startswith("ref: ") else None
    expected = ref.read_text().strip() if ref is not None and ref.exists() else None
    commit = git_commit()
    assert re.fullmatch(r"[0-9a-f]{40}", commit)
    if expected is not None:  # a packed ref has no file of its own
        assert commit == expected
