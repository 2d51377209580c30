"""``jerkadm video``: one episode rendered offscreen to an mp4, with the limiter's live state beside it.

    jerkadm video (--policy runs/NAME | --params table1) [--env ID] [--seed S] [--out episode.mp4]

Each frame is the env's ``rgb_array`` picture of the robot with, on its
right, a panel drawn with matplotlib (Agg): the limiter parameters in force
(J, J_y, J_s, P, H, and V, A), and the last :data:`TRACE_SECONDS` of
f_hat_c = k_c c (the motor-torque estimate, Nm) and of the commanded
acceleration a (rad/s^2) of every controlled joint, at the full 500 Hz of
the control loop. The chatter of Figs. 8 and 10 is tens of Hz, faster than
any video's frame rate: it shows in the traces; the bouncing of Fig. 9
shows in the picture too.

A trained policy decides every env step (0.1 s unless its config says
otherwise), so its video has one frame per decision (10 fps). A constant
parameter set (``--params``) has no such step: the env then runs
``1 / (fps T)`` control ticks per frame (``--fps``, default
:data:`DEFAULT_FPS`), the same episode at a smoother frame rate.

Needs an offscreen OpenGL backend (``MUJOCO_GL=egl`` or ``osmesa``; on a
machine without a display the command picks one that works) and an ffmpeg
writer (imageio-ffmpeg, a dependency of jerkadm).
"""

from __future__ import annotations

import math
import os
import platform
import subprocess
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..common.errors import UsageError

__all__ = ["record_episode", "VideoResult", "ensure_offscreen_backend", "load_policy", "DEFAULT_FPS"]

#: Frame rate (frames per simulated second) of a ``--params`` video; 1/(fps T) must be a whole number of ticks.
DEFAULT_FPS = 25
#: Size of the robot picture, pixels (multiples of 16, as H.264 wants).
FRAME_WIDTH, FRAME_HEIGHT = 640, 480
#: Width of the panel beside it, pixels (a multiple of 16).
PANEL_WIDTH = 560
#: Seconds of f_hat_c and a history the panel shows.
TRACE_SECONDS = 2.0
#: Dots per inch of the panel (sets the font size against its pixels).
PANEL_DPI = 100
#: H.264 block size: frame sides must be multiples of it.
MACRO_BLOCK = 16
#: imageio-ffmpeg quality, 0 (worst) to 10 (best).
VIDEO_QUALITY = 7
#: The free camera looks at this mix of the tool's and the robot base's positions (tool weight) ...
CAMERA_TOOL_WEIGHT = 0.7
#: ... from this distance scale (MuJoCo's model.stat.extent, m), close enough to see a bounce.
CAMERA_EXTENT = 0.7
#: A point on the robot's base axis at shoulder height, m (world frame).
BASE_POINT = (0.0, 0.0, 0.15)
#: Baseline names ``--params`` accepts (else a tune-fixed result JSON).
PARAM_SETS = ("table1", "simplejerk", "linear")


@dataclass
class VideoResult:
    """What :func:`record_episode` wrote."""

    path: str
    frames: int
    fps: float
    seconds: float  # simulated time covered, s
    termination_reason: str


def ensure_offscreen_backend() -> str | None:
    """On a machine without a display, set MUJOCO_GL to an offscreen backend that works, before MuJoCo loads.

    MuJoCo reads MUJOCO_GL when it is first imported, so this must run
    before anything imports ``jerkadm_env``. Leaves a MUJOCO_GL the user set
    alone. Returns the value in force (None: MuJoCo's default).
    """
    if "MUJOCO_GL" in os.environ or "mujoco" in sys.modules:
        return os.environ.get("MUJOCO_GL")
    if platform.system() != "Linux" or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    code = "from jerkadm_env.envs.rendering import pick_offscreen_backend as p; print(p() or '')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    backend = out.stdout.strip().splitlines()[-1] if out.returncode == 0 and out.stdout.strip() else ""
    if backend:
        os.environ["MUJOCO_GL"] = backend
    return backend or None


def load_policy(policy: str | None, params: str | None):
    """The policy to play: a run directory (SB3 model) or a constant parameter set."""
    from ..training.validate import check_file, check_run_dir
    from .policies import BASELINES, BestFixed

    if policy is not None:
        check_run_dir(policy)
        from ..training.runs import load_checked

        return load_checked(policy)  # a shipped model: its hashes are checked first
    assert params is not None  # the callers give exactly one of policy and params
    by_name = {name.lower(): make for name, make in BASELINES.items()}
    if params.lower() in by_name:
        return by_name[params.lower()]()
    if not params.endswith(".json"):
        raise UsageError(
            f"--params must be one of {', '.join(PARAM_SETS)} or a tune-fixed result .json, got {params!r}"
        )
    check_file(params, "--params file")
    return BestFixed.load(params)


def _ticks_per_frame(fps: float) -> int:
    """Control ticks per frame for a constant-parameter video at ``fps``."""
    from jerkadm_env.robots.sim.plant import CONTROL_PERIOD

    ticks = 1.0 / (fps * CONTROL_PERIOD)
    if fps <= 0 or abs(ticks - round(ticks)) > 1e-9 or round(ticks) < 1:
        raise UsageError(
            f"--fps must divide {1.0 / CONTROL_PERIOD:.0f} Hz (the control rate) into whole ticks, got {fps}"
        )
    return int(round(ticks))


def record_episode(
    out: str,
    *,
    policy: str | None = None,
    params: str | None = None,
    env_id: str | None = None,
    seed: int = 0,
    fps: float | None = None,
    seconds: float | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> VideoResult:
    """Play one episode from ``reset(seed=seed)`` and write it to ``out`` (mp4).

    Args:
        out: the video file to write (its directory is created).
        policy: a training run directory (``jerkadm train``'s output); or
        params: "table1", "simplejerk", "linear" or a tune-fixed result JSON.
        env_id: the env (default: the run's env, else jerkadm/PoleContact-v0).
        seed: the episode's seed.
        fps: frames per simulated second (``params`` only; a policy's video
            has one frame per env step).
        seconds: cut the experiment to this many simulated seconds (s).
        env_kwargs: more keyword arguments for the env (default for a trained policy: the draws it was
            trained on, its ``trained_draws``).

    Raises:
        UsageError: for a missing run or file, an unknown parameter set,
            env id or env kwarg, an fps that is not a whole number of ticks,
            or a missing ffmpeg writer.
        RenderUnavailable: when no offscreen OpenGL backend works.
    """
    import gymnasium as gym

    from ..training.validate import check_env_config
    from .evaluate import TrainedPolicy

    if (policy is None) == (params is None):
        raise UsageError("give exactly one of --policy runs/NAME and --params table1|simplejerk|linear|FILE.json")
    if seconds is not None and not (math.isfinite(seconds) and seconds > 0):
        raise UsageError(f"--seconds must be > 0, got {seconds}")
    writer_cls = _ffmpeg_writer()
    pol = load_policy(policy, params)
    trained = isinstance(pol, TrainedPolicy)
    env_id = env_id or getattr(pol, "env_id", None) or "jerkadm/PoleContact-v0"
    if env_kwargs is None and trained:  # by default the episodes it was trained on
        env_kwargs = dict(pol.trained_draws)
    kwargs = {**(env_kwargs or {}), **getattr(pol, "env_kwargs", {})}
    if trained and fps is not None:
        raise UsageError("--fps goes with --params: a trained policy's video has one frame per env step")
    if not trained:
        kwargs["ticks_per_step"] = _ticks_per_frame(fps or DEFAULT_FPS)
    if seconds is not None:
        kwargs["episode_seconds"] = float(seconds)
    check_env_config(env_id, kwargs)
    env = gym.make(
        env_id,
        disable_env_checker=True,
        render_mode="rgb_array",
        width=FRAME_WIDTH,
        height=FRAME_HEIGHT,
        record_trace=True,
        **kwargs,
    ).unwrapped  # the experiment's own end stops the episode
    try:
        return _play(env, pol, env_id, seed, out, writer_cls)
    finally:
        env.close()


def _ffmpeg_writer():
    """The ffmpeg writer of imageio, or a UsageError that says what to install."""
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise UsageError("writing mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg") from None
    return imageio


def _frame_the_tool(env) -> None:
    """Point the default free camera at the tool (it is read when the renderer is made, after reset).

    Changes only model.stat, which MuJoCo uses for visualisation, never for physics.
    """
    from jerkadm_env.robots.sim.plant import EE_SITE

    tool = env.data.site(EE_SITE).xpos
    env.model.stat.center[:] = CAMERA_TOOL_WEIGHT * tool + (1.0 - CAMERA_TOOL_WEIGHT) * np.asarray(BASE_POINT)
    env.model.stat.extent = CAMERA_EXTENT


def _play(env, pol, env_id: str, seed: int, out: str, imageio) -> VideoResult:
    obs, info = env.reset(seed=seed)
    _frame_the_tool(env)
    fps = float(env.metadata["render_fps"])
    panel = _Panel(env, env_id, getattr(pol, "name", "policy"), seed)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    frames, reason = 0, ""
    with imageio.get_writer(
        out, fps=fps, codec="libx264", quality=VIDEO_QUALITY, macro_block_size=MACRO_BLOCK, ffmpeg_log_level="error"
    ) as writer:
        while True:
            action, _ = pol.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            writer.append_data(np.concatenate([env.render(), panel.draw(info)], axis=1))
            frames += 1
            if terminated or truncated:
                reason = info["termination_reason"]
                break
    panel.close()
    return VideoResult(out, frames, fps, float(info["time"]), reason)


class _Panel:
    """The matplotlib panel beside the picture: live parameters, scrolling f_hat_c and a."""

    def __init__(self, env, env_id: str, policy_name: str, seed: int) -> None:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.env = env
        self.fig = Figure(figsize=(PANEL_WIDTH / PANEL_DPI, FRAME_HEIGHT / PANEL_DPI), dpi=PANEL_DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        grid = self.fig.add_gridspec(
            3, 1, height_ratios=(0.8, 1, 1), hspace=0.45, left=0.16, right=0.97, top=0.97, bottom=0.09
        )
        self.text_ax = self.fig.add_subplot(grid[0])
        self.text_ax.axis("off")
        self.title = f"{env_id.split('/')[-1]}  {policy_name}  seed {seed}"
        self.text = self.text_ax.text(
            0.0, 1.0, "", va="top", ha="left", family="monospace", fontsize=8.5, transform=self.text_ax.transAxes
        )
        self.tau_ax = self.fig.add_subplot(grid[1])
        self.acc_ax = self.fig.add_subplot(grid[2], sharex=self.tau_ax)
        self.tau_ax.set_ylabel("f_hat_c [Nm]", fontsize=8)
        self.acc_ax.set_ylabel("a [rad/s^2]", fontsize=8)
        self.acc_ax.set_xlabel("t [s]", fontsize=8)
        for ax in (self.tau_ax, self.acc_ax):
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        self.tau_lines: list = []
        self.acc_lines: list = []
        self.tau_lim = self.acc_lim = 0.0

    def draw(self, info: dict[str, Any]) -> np.ndarray:
        """The panel after the step that returned ``info``: (FRAME_HEIGHT, PANEL_WIDTH, 3) uint8."""
        trace = self.env.episode_trace()
        lim = self.env.limiter
        per_joint = np.ndim(lim.J) > 0
        mean = " (mean over joints)" if per_joint else ""
        self.text.set_text(
            f"{self.title}\n"
            f"t {info['time']:5.2f} s   contact {'yes' if info['contact'] else 'no '}   {info['termination_reason']}\n"
            f"J   {info['J']:8.1f} rad/s^3   J_y {info['Jy']:8.1f} rad/s^3\n"
            f"J_s {info['Js']:8.1f} rad/s^3   P   {1e3 * info['P']:8.2f} ms\n"
            f"H   {info['H']:8.1f} 1/s       V {float(np.mean(lim.V)):.2f} rad/s  A {float(np.mean(lim.A)):.2f} rad/s^2{mean}"
        )
        t = trace.t
        keep = t >= t[-1] - TRACE_SECONDS
        tau = trace.tau_motor[keep][:, trace.joints]
        acc = trace.a_cmd[keep]
        if not self.tau_lines:
            for i, j in enumerate(trace.joints):
                (line,) = self.tau_ax.plot([], [], lw=0.7, label=f"joint {j}")
                self.tau_lines.append(line)
                (line,) = self.acc_ax.plot([], [], lw=0.7, color=self.tau_lines[i].get_color())
                self.acc_lines.append(line)
            if len(trace.joints) > 1:
                self.tau_ax.legend(fontsize=6, ncol=3, loc="upper left")
        for i in range(tau.shape[1]):
            self.tau_lines[i].set_data(t[keep], tau[:, i])
            self.acc_lines[i].set_data(t[keep], acc[:, i])
        # y ranges only grow, so that a calm stretch after a bounce still looks calm
        self.tau_lim = max(self.tau_lim, float(np.max(np.abs(tau))) * 1.1, 1e-3)
        self.acc_lim = max(self.acc_lim, float(np.max(np.abs(acc))) * 1.1, 1e-3)
        self.tau_ax.set_ylim(-self.tau_lim, self.tau_lim)
        self.acc_ax.set_ylim(-self.acc_lim, self.acc_lim)
        self.tau_ax.set_xlim(max(t[-1] - TRACE_SECONDS, 0.0), max(t[-1], TRACE_SECONDS))
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()

    def close(self) -> None:
        self.fig.clear()
