"""Rendering without a display raises a clear error; it never ends the process."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import pytest

import jerkadm_env  # noqa: F401  (registers the ids)
from jerkadm_env.envs import JerkAdmittanceTuningEnv
from jerkadm_env.envs.rendering import RenderUnavailable

#: Exit code the child scripts use for "the check raised" (neither 0 nor MuJoCo's exit code 1).
RAISED = 3
linux_only = pytest.mark.skipif(platform.system() != "Linux", reason="DISPLAY/WAYLAND_DISPLAY decide only on Linux")
offscreen = pytest.mark.skipif(
    os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"),
    reason="no offscreen OpenGL backend (tests/conftest.py found neither egl nor osmesa)",
)


def headless_env(**overrides: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return {**env, **overrides}


def run_child(script: str, env: dict[str, str], cwd) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )


@linux_only
def test_human_mode_without_a_display_raises_at_reset(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("jerkadm/HandGuide-v0", render_mode="human", disable_env_checker=True)
    with pytest.raises(gym.error.DependencyNotInstalled, match="DISPLAY") as info:
        env.reset(seed=0)
    assert isinstance(info.value, RuntimeError)
    assert "rgb_array" in str(info.value)  # says what to do instead
    env.close()


@linux_only
def test_human_mode_where_glfw_cannot_initialise_raises(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":4242")  # a display no server answers on
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = JerkAdmittanceTuningEnv("pole_contact", render_mode="human")
    with pytest.raises(RenderUnavailable, match="GLFW cannot open a window on DISPLAY=':4242'"):
        env.reset(seed=0)
    with pytest.raises(RenderUnavailable):  # render() before any viewer checks too
        env.render()
    env.close()


@linux_only
def test_full_gymnasium_check_env_ends_in_an_exception_not_a_dead_process(tmp_path):
    """The issue's report: ``check_env`` with its render check used to end the process inside GLFW."""
    out = run_child(
        f"""
        import sys
        import gymnasium as gym
        import jerkadm_env
        from gymnasium.utils.env_checker import check_env
        try:
            check_env(gym.make("jerkadm/HandGuide-v0").unwrapped)
        except Exception as exc:
            print("RAISED", type(exc).__name__, exc)
            sys.exit({RAISED})
        print("PASSED")
        """,
        headless_env(),
        tmp_path,
    )
    assert out.returncode == RAISED, out.stdout + out.stderr[-3000:]
    assert "RAISED RenderUnavailable" in out.stdout and "render_mode='human'" in out.stdout
    assert "could not initialize GLFW" not in out.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()  # the probe's MuJoCo log stays out of the user's folder


@linux_only
def test_rgb_array_with_a_backend_that_cannot_work_names_mujoco_gl(tmp_path):
    out = run_child(
        f"""
        import sys
        import gymnasium as gym
        import jerkadm_env
        env = gym.make("jerkadm/PoleContact-v0", render_mode="rgb_array", width=32, height=32)
        env.reset(seed=0)
        try:
            env.render()
        except Exception as exc:
            print("RAISED", type(exc).__name__, exc)
            sys.exit({RAISED})
        print("RENDERED")
        """,
        headless_env(MUJOCO_GL="glfw"),  # GLFW needs a display
        tmp_path,
    )
    assert out.returncode == RAISED, out.stdout + out.stderr[-3000:]
    assert "RAISED RenderUnavailable" in out.stdout
    assert "MUJOCO_GL=glfw" in out.stdout
    if os.environ.get("MUJOCO_GL") in ("egl", "osmesa"):  # conftest found one that works: the message names it
        assert f"set MUJOCO_GL={os.environ['MUJOCO_GL']}" in out.stdout or "MUJOCO_GL=egl" in out.stdout


@offscreen
def test_full_check_env_passes_with_rgb_array_offscreen():
    env = JerkAdmittanceTuningEnv("pole_contact", render_mode="rgb_array", width=64, height=48)
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no spec to test other render modes": this env has none
        check_env(env)  # render check included
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.std() > 0  # a picture, not a blank
    env.close()
