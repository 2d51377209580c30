"""What a result file records of where it came from: the commit, the CPU and the library versions."""

from __future__ import annotations

import pathlib
import re

import mujoco
import numpy as np

from agents.common.provenance import SIMD_FLAGS, environment, git_commit


def test_environment_names_the_installed_libraries_and_the_cpu():
    env = environment()
    assert env["packages"]["mujoco"] == mujoco.__version__
    assert env["packages"]["numpy"] == np.__version__
    assert env["packages"]["torch"] is not None and env["cores"] >= 1
    assert isinstance(env["cpu"], str) and env["cpu"]
    assert set(env["cpu_flags"]) <= set(SIMD_FLAGS)
    if pathlib.Path("/proc/cpuinfo").exists():  # the flags are the CPU's own, read from its list
        flags = pathlib.Path("/proc/cpuinfo").read_text()
        assert ("avx512f" in flags.split()) == ("avx512f" in env["cpu_flags"])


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


def test_a_change_to_tracked_files_marks_the_commit_and_an_untracked_file_does_not(tmp_path):
    """The provenance module, copied into a repository of its own, reports that repository's state."""
    import importlib.util
    import shutil
    import subprocess

    import agents.common.provenance as provenance

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    module = tmp_path / "provenance.py"
    shutil.copy(provenance.__file__, module)
    git("add", "provenance.py")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "start")
    spec = importlib.util.spec_from_file_location("provenance_copy", module)
    assert spec is not None and spec.loader is not None
    copy = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(copy)
    clean = copy.git_commit(mark_uncommitted=True)
    assert re.fullmatch(r"[0-9a-f]{40}", clean) and clean != git_commit()
    (tmp_path / "notes.txt").write_text("untracked\n")
    assert copy.git_commit(mark_uncommitted=True) == clean
    module.write_text(module.read_text() + "\n# changed\n")
    assert copy.git_commit(mark_uncommitted=True) == clean + "+uncommitted"
    assert copy.git_commit() == clean
