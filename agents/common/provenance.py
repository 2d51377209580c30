"""Where a run or a result came from: the commit of the code that made it, and the machine and libraries.

An episode is a deterministic function of its seed on one machine and install. Across CPUs, torch's
float32 kernels (the policy) and MuJoCo releases (the physics) differ in the last bits, and an episode
with contact amplifies them, so a result records both (:func:`environment`).
"""

from __future__ import annotations

import os
import subprocess

__all__ = ["git_commit", "environment", "PROVENANCE_PACKAGES"]

#: The libraries whose release changes the numbers of an episode or a policy's action.
PROVENANCE_PACKAGES = ("mujoco", "numpy", "numba", "torch", "stable-baselines3", "gymnasium")

#: Seconds that ``git rev-parse`` may take before the commit is reported as unknown.
GIT_TIMEOUT_S = 10


#: What :func:`git_commit` appends when tracked files differ from the commit.
UNCOMMITTED_MARK = "+uncommitted"


def _git(*args: str) -> str | None:
    """``git ARGS`` in this checkout: its stdout, or None when git fails or is not there."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=GIT_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_commit(mark_uncommitted: bool = False) -> str:
    """The checkout's HEAD commit (40 hex digits), or ``"unknown"`` outside a git checkout.

    With ``mark_uncommitted``, ``"+uncommitted"`` follows when tracked files differ from it (the
    result was made by code that no commit holds).
    """
    head = _git("rev-parse", "HEAD")
    if not head:
        return "unknown"
    if mark_uncommitted and _git("status", "--porcelain", "--untracked-files=no"):
        return head + UNCOMMITTED_MARK
    return head


#: The CPU's vector extensions that change floating-point results between machines: numpy and
#: MuJoCo pick their kernels (e.g. numpy's AVX-512 power and exp) by them.
SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl")


def _cpu_flags() -> list[str]:
    """Which of :data:`SIMD_FLAGS` the CPU has (/proc/cpuinfo; empty where it cannot be read)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    have = set(line.split(":", 1)[1].split())
                    return [f for f in SIMD_FLAGS if f in have]
    except OSError:
        pass
    return []


def _cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), or the platform's processor string."""
    import platform

    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def environment() -> dict[str, object]:
    """The machine and library versions a result was made with.

    Returns:
        ``{"machine", "cpu", "cpu_flags", "cores", "python", "packages": {name: version or None}}``;
        ``cpu_flags``: the vector extensions of :data:`SIMD_FLAGS` the CPU has, since results of the
        same code and libraries differ in the last bits between CPUs that differ in them.
    """
    import platform
    from importlib import metadata

    packages: dict[str, str | None] = {}
    for name in PROVENANCE_PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    return {
        "machine": platform.machine(),
        "cpu": _cpu_model(),
        "cpu_flags": _cpu_flags(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "packages": packages,
    }
