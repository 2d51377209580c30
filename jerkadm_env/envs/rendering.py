"""Headless-safe rendering: find out whether a window or an offscreen context can open.

MuJoCo's passive viewer calls GLFW from C++; when GLFW cannot initialise
(no display) it prints "ERROR: could not initialize GLFW" and ends the
process: nothing can be caught. An offscreen ``mujoco.Renderer`` with a
backend that does not work here raises an error that does not say which
setting to change. So before either is created the env asks these checks,
which try the same thing in a child process (cached per setting, about
0.5 s the first time) and raise :class:`RenderUnavailable` with the fix.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, so the backend
of a running process cannot be switched: the offscreen check names the
backends that work on this machine, to set before Python starts.
:func:`pick_offscreen_backend` is for launchers that set it for a child.
"""

from __future__ import annotations

import functools
import os
import platform
import subprocess
import sys
import tempfile

from gymnasium.error import DependencyNotInstalled

__all__ = [
    "RenderUnavailable",
    "check_human_display",
    "check_offscreen_gl",
    "pick_offscreen_backend",
    "OFFSCREEN_BACKENDS",
]

#: Offscreen OpenGL backends of MuJoCo on a machine without a display, in order of preference.
OFFSCREEN_BACKENDS = ("egl", "osmesa")
#: Seconds a probe may take before it counts as failed (a first EGL start can be slow).
PROBE_TIMEOUT = 60.0
#: Characters of a failed probe's last stderr line kept in the error message.
REASON_CHARS = 200
#: Environment variables that decide whether rendering works (the probes' cache key).
DISPLAY_VARS = ("DISPLAY", "WAYLAND_DISPLAY")
GL_VAR = "MUJOCO_GL"

_GLFW_PROBE = "import sys, glfw; ok = glfw.init(); ok and glfw.terminate(); sys.exit(0 if ok else 1)"
_OFFSCREEN_PROBE = "import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8).close()"


class RenderUnavailable(DependencyNotInstalled, RuntimeError):
    """The requested render mode cannot work in this process; the message says what to set or install.

    A :class:`gymnasium.error.DependencyNotInstalled` and a RuntimeError, so
    that code catching either sees it.
    """


def check_human_display() -> None:
    """Raise RenderUnavailable unless a GLFW window can open (``render_mode="human"``).

    On Linux, no ``DISPLAY`` and no ``WAYLAND_DISPLAY`` fails at once;
    otherwise GLFW is initialised in a child process, so that a failure
    cannot end this one.
    """
    headless_hint = (
        "On a machine without a display use render_mode='rgb_array' with MUJOCO_GL=egl or osmesa "
        "(jerkadm video renders an episode to an mp4)."
    )
    if platform.system() == "Linux" and not any(os.environ.get(v) for v in DISPLAY_VARS):
        raise RenderUnavailable(
            f"render_mode='human' needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set. {headless_hint}"
        )
    ok, reason = _probe(_GLFW_PROBE, _key())
    if not ok:
        shown = ", ".join(f"{v}={os.environ[v]!r}" for v in DISPLAY_VARS if os.environ.get(v)) or "the default display"
        raise RenderUnavailable(
            f"render_mode='human': GLFW cannot open a window on {shown} ({reason}). {headless_hint}"
        )


def check_offscreen_gl() -> None:
    """Raise RenderUnavailable unless MuJoCo can render offscreen with this ``MUJOCO_GL`` (``render_mode="rgb_array"``).

    The message names MUJOCO_GL, its value, and the offscreen backends that
    do work here (or what to install when none does).
    """
    backend = os.environ.get(GL_VAR, "")
    ok, reason = _offscreen(backend)
    if ok:
        return
    working = [b for b in OFFSCREEN_BACKENDS if b != backend and _offscreen(b)[0]]
    if working:
        fix = f"set {GL_VAR}={working[0]} before Python starts (it works on this machine)"
    else:
        fix = (
            f"neither {GL_VAR}=egl nor {GL_VAR}=osmesa works on this machine either: install EGL "
            "(apt-get install libegl1, with Mesa or a GPU driver) or OSMesa (apt-get install libosmesa6)"
        )
    shown = f"{GL_VAR}={backend}" if backend else f"{GL_VAR} unset (GLFW, which needs a display)"
    raise RenderUnavailable(f"render_mode='rgb_array': MuJoCo cannot render offscreen with {shown} ({reason}); {fix}")


def pick_offscreen_backend() -> str | None:
    """The first MUJOCO_GL value that renders offscreen here: the current one, then egl, osmesa; None if none."""
    current = os.environ.get(GL_VAR)
    for backend in ([current] if current else []) + [b for b in OFFSCREEN_BACKENDS if b != current]:
        if _offscreen(backend)[0]:
            return backend
    return None


def _offscreen(backend: str) -> tuple[bool, str]:
    return _probe(_OFFSCREEN_PROBE, _key(**{GL_VAR: backend}))


def _key(**overrides: str) -> tuple[tuple[str, str], ...]:
    """The variables that decide the outcome, as a hashable cache key."""
    values = {v: os.environ.get(v, "") for v in (*DISPLAY_VARS, GL_VAR)}
    return tuple(sorted({**values, **overrides}.items()))


@functools.cache
def _probe(code: str, key: tuple[tuple[str, str], ...]) -> tuple[bool, str]:
    """Run ``code`` in a child Python with the variables of ``key``; (it exited 0, why not)."""
    env = {**os.environ, **dict(key)}
    env = {k: v for k, v in env.items() if v != "" or k not in (*DISPLAY_VARS, GL_VAR)}
    try:
        # in a scratch folder: a failing MuJoCo writes MUJOCO_LOG.TXT into its working directory
        with tempfile.TemporaryDirectory(prefix="jerkadm-gl-probe-") as scratch:
            out = subprocess.run(
                [sys.executable, "-c", code],
                env=env,
                cwd=scratch,
                capture_output=True,
                text=True,
                timeout=PROBE_TIMEOUT,
            )
    except subprocess.TimeoutExpired:
        return False, f"no answer within {PROBE_TIMEOUT:.0f} s"
    except OSError as exc:
        return False, str(exc)
    if out.returncode == 0:
        return True, ""
    lines = [ln.strip() for ln in out.stderr.splitlines() if ln.strip()]
    return False, (lines[-1] if lines else f"exit code {out.returncode}")[:REASON_CHARS]
