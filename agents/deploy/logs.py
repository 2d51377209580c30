"""What a deployment leaves behind: the ``.npz`` log, its figure and the cycles' timing report.

Units: rad, rad/s, Nm, s; timings in ms.
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from .config import MS, DeployConfig

if TYPE_CHECKING:
    from .run import DeployResult

__all__ = ["TIMING_PERCENTILES", "timing_summary", "format_timing", "write_log", "plot_log"]


#: Percentiles of the timing report.
TIMING_PERCENTILES = (50, 99)


def timing_summary(result: DeployResult) -> dict[str, float]:
    """The run's timing: each tick's compute and each cycle's busy time, the tuner's timings, the overruns.

    Tick compute time (cycle start to speedJ sent and advance), cycle busy time (to waitPeriod), and in the
    tuner's process the policy's inference, the observation and each decision's latency (each ms: p50, p99,
    max), and the overruns (busy > T).
    """
    out: dict[str, float] = {
        "ticks": float(len(result.compute_s)),
        "overruns": float(result.overruns),
        "period_ms": result.dt * MS,
    }
    for label, xs in (
        ("compute", result.compute_s),
        ("busy", result.busy_s),
        ("inference", np.asarray(result.tuner.inference_s)),
        ("observe", np.asarray(result.tuner.observe_s)),
        ("latency", np.asarray(result.tuner.latency_s[1:])),  # the first decision is made before the run
    ):
        if len(xs):
            for p in TIMING_PERCENTILES:
                out[f"{label}_p{p}_ms"] = float(np.percentile(xs, p) * MS)
            out[f"{label}_max_ms"] = float(np.max(xs) * MS)
    return out


def format_timing(summary: dict[str, float]) -> str:
    """The timing summary as one line for the screen."""

    def part(label: str) -> str:
        if f"{label}_max_ms" not in summary:
            return f"{label}: none"
        return (
            f"{label} p50 {summary[f'{label}_p50_ms']:.3f} ms, p99 {summary[f'{label}_p99_ms']:.3f} ms, "
            f"max {summary[f'{label}_max_ms']:.3f} ms"
        )

    return (
        f"{int(summary['ticks'])} ticks of {summary['period_ms']:.1f} ms: tick {part('compute')}; cycle "
        f"{part('busy')} ({int(summary['overruns'])} overruns); tuner process: policy {part('inference')}, "
        f"observation {part('observe')}, decision {part('latency')}"
    )


def write_log(path: str, result: DeployResult, cfg: DeployConfig, extra: dict[str, Any] | None = None) -> str:
    """Write the run's log (``.npz``); returns the path.

    The log holds the robot-measurable Trace fields, per-window policy records, timing, status and reason.
    ``contact`` and ``phase`` are simulation-only and not in it.
    """
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tuner = result.tuner
    lims = tuner.limiters[: len(tuner.applied_at)]  # the decisions that came into force
    windows = {k: np.array([d[k] for d in lims]) for k in ("J", "Jy", "Js", "P", "H")}
    meta = {
        "status": result.status.name,
        "reason": result.reason,
        "refused": result.refused,
        "exit_code": result.exit_code,
        "config": dataclasses.asdict(cfg),
        "preflight": result.preflight,
        "timing": timing_summary(result),
        "stop_errors": result.stop_errors,
        "decision_delay": result.decision_delay,
        "missed_windows": list(tuner.missed),
        "lateness_s": result.lateness_s,
        **(extra or {}),
    }
    np.savez(
        path,
        t=np.arange(result.ticks) * result.dt,
        **cast("dict[str, Any]", result.arrays),  # numpy's stub: a **dict[str, ndarray] could fill allow_pickle
        compute_s=result.compute_s,
        busy_s=result.busy_s,
        window_t=np.array(tuner.applied_at, dtype=np.float64) * result.dt,
        window_applied_tick=np.array(tuner.applied_at, dtype=np.int64),
        **cast("dict[str, Any]", {f"window_{k}": v for k, v in windows.items()}),  # numpy's stub, as above
        actions=np.array(tuner.actions),
        observations=np.array(tuner.observations),
        inference_s=np.array(tuner.inference_s),
        observe_s=np.array(tuner.observe_s),
        latency_s=np.array(tuner.latency_s),
        status=np.int64(result.status),
        exit_code=np.int64(result.exit_code),
        reason=np.str_(result.reason or ""),
        meta=np.str_(json.dumps(meta, default=float)),
    )
    return path


def plot_log(path: str, result: DeployResult, title: str = "jerkadm deploy") -> str:
    """Draw a figure like the paper's Figs. 8-10; returns the path.

    It shows q and p_d, f_hat_c and f, a, j of the controlled joints, and the limiter parameters the
    policy chose.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, t = result.arrays, np.arange(result.ticks) * result.dt
    joints = list(result.tuner.joints)
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    axes[0].plot(t, a["q"][:, joints], label="q (measured)")
    axes[0].plot(t, a["pd"], "--", label="p_d")
    axes[0].set_ylabel("rad")
    axes[1].plot(t, a["tau_motor"][:, joints], label="f_hat_c = k_c c")
    axes[1].plot(t, a["f"], label="f (after deadzone)")
    axes[1].set_ylabel("Nm")
    axes[2].plot(t, a["a_cmd"], label="a")
    axes[2].set_ylabel("rad/s^2")
    axes[3].plot(t, a["j_cmd"], label="j")
    axes[3].set_ylabel("rad/s^3")
    tuner = result.tuner
    applied = len(tuner.applied_at)  # decisions that came into force
    wt = np.array(tuner.applied_at) * result.dt
    for k in ("J", "Jy", "Js", "H"):
        axes[4].step(wt, [d[k] for d in tuner.limiters[:applied]], where="post", label=k)
    axes[4].set_yscale("log")
    axes[4].set_xlabel("t (s)")
    for ax in axes:
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    end = f"{result.status.name}: {result.reason}" if result.reason else "completed"
    axes[0].set_title(f"{title} ({end})"[:120], fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
