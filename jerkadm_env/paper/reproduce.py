"""Reproduce the paper's Fig. 6 and Experiments I-III in simulation.

``reproduce(out_dir)`` writes ``fig6.png``, ``fig8_exp1.png``,
``fig9_exp2.png``, ``fig10_exp3.png`` and ``claims.json``: for each claim of
the paper, the measured numbers and whether the simulation shows it.

The vibration metric is :func:`jerkadm_env.metrics.band_rms`: the RMS of
the part of a signal above ``CHATTER_CUTOFF_HZ`` (10 Hz), of the motor
torque estimate f_hat_c = k_c c (Nm, summed over the controlled joints) and
of the commanded acceleration a_k (rad/s^2, summed likewise), per period of
each experiment. The thresholds below are fixed before looking at results
and are the paper's words made numeric: "less" is a ratio below 1, "much
less" a ratio below ``MUCH_LESS_RATIO``.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from ..control.admittance import Variant
from ..metrics import CHATTER_CUTOFF_HZ, band_rms, contact_losses
from ..robots.sim.plant import CONTROL_PERIOD, DEFAULT_DEADTIME, URPlant
from ..robots.ur3e import N_JOINTS
from ..tasks.experiment import HOME_POSE, Trace, run_experiment

__all__ = ["reproduce", "measure_fig6", "experiment_metrics", "MUCH_LESS_RATIO"]

#: "much less" in the paper: cP's vibration below this fraction of cN's.
MUCH_LESS_RATIO = 0.5
#: "returns smoothly to pd": final |q - pd| below this (rad) ...
RETURN_TOLERANCE = 0.01
#: ... and the release period's acceleration vibration below this (rad/s^2).
RETURN_SMOOTH_VIB = 0.5
#: Plain admittance is "unstable or divergent" in contact when it stops, diverges,
#: or its acceleration vibration exceeds cP's by this factor.
UNSTABLE_FACTOR = 5.0

#: Fig. 6 test signals (paper Sec. 4.2).
FIG6_SLOW_ACC = 0.1  # rad/s^2, A* of Figs. 6(a), (b)
FIG6_FAST_ACC = 10.0  # rad/s^2, A* of Figs. 6(c), (d)
FIG6_SINE_AMP = 0.2  # rad/s
FIG6_SINE_FREQ = 0.25  # Hz
FIG6_STEP = 0.05  # rad/s, the step of Fig. 6(c)
FIG6_JOINT = 0


def measure_fig6(deadtime: float = DEFAULT_DEADTIME) -> dict[str, Any]:
    """Drive joint 0 with speedJ as in Fig. 6 and measure v, v_r and v_s.

    Returns the traces (t, v, v_r, v_s per panel) and the figures: the
    deadtime between a step of v and the first change of v_r (s), the largest
    |dv_r/dt| under A* = 0.1 (rad/s^2), and the RMS of v_s - v_r (rad/s).
    """
    T = CONTROL_PERIOD
    panels: dict[str, dict[str, np.ndarray]] = {}

    def drive(name: str, duration: float, acc: float, v_of_t) -> None:
        plant = URPlant("hand", deadtime=deadtime)
        plant.reset(np.asarray(HOME_POSE))
        n = int(round(duration / T))
        rec = {k: np.zeros(n) for k in ("t", "v", "v_r", "v_s")}
        cmd = np.zeros(N_JOINTS)
        for k in range(n):
            t = k * T
            cmd[FIG6_JOINT] = v_of_t(t)
            rec["t"][k] = t
            rec["v"][k] = cmd[FIG6_JOINT]
            rec["v_r"][k] = plant.getTargetQd()[FIG6_JOINT]
            rec["v_s"][k] = plant.getActualQd()[FIG6_JOINT]
            plant.speedJ(cmd, acc)
            plant.advance()
        panels[name] = rec

    drive("a_sine", 8.0, FIG6_SLOW_ACC, lambda t: FIG6_SINE_AMP * math.sin(2 * math.pi * FIG6_SINE_FREQ * t))
    drive("b_parabola", 8.0, FIG6_SLOW_ACC, lambda t: min(0.5, (t - 1.0) ** 2 / 40.0) if t >= 1.0 else 0.0)
    step_t = 0.1
    drive("c_step", 0.3, FIG6_FAST_ACC, lambda t: FIG6_STEP if t >= step_t - 1e-12 else 0.0)
    c = panels["c_step"]
    moved = np.flatnonzero(np.abs(c["v_r"]) > 0.0)
    measured_deadtime = float(c["t"][moved[0]] - step_t) if len(moved) else float("nan")
    slow_rates = [np.max(np.abs(np.diff(panels[p]["v_r"]))) / T for p in ("a_sine", "b_parabola")]
    tracking = [float(np.sqrt(np.mean((panels[p]["v_s"] - panels[p]["v_r"]) ** 2))) for p in ("a_sine", "b_parabola")]
    return {
        "panels": panels,
        "deadtime_configured_s": deadtime,
        "deadtime_measured_s": measured_deadtime,
        "vr_max_rate_rad_s2": float(max(slow_rates)),
        "vs_minus_vr_rms_rad_s": float(max(tracking)),
        "v_rms_rad_s": float(np.sqrt(np.mean(panels["a_sine"]["v"] ** 2))),
    }


def experiment_metrics(tr: Trace) -> dict[str, Any]:
    """Per-phase vibration of f_hat_c and a_cmd, and contact and safety figures."""
    j = list(tr.joints)
    out: dict[str, Any] = {"stop_reason": tr.stop_reason, "ticks": int(len(tr.t))}
    for ph in dict.fromkeys(tr.phase):
        m = tr.mask(ph)
        out[str(ph)] = {
            "vib_tau_Nm": float(band_rms(tr.tau_motor[m][:, j], tr.dt).sum()),
            "vib_acc_rad_s2": float(band_rms(tr.a_cmd[m], tr.dt).sum()),
            "seconds": float(m.sum() * tr.dt),
        }
    if tr.name == "exp2":
        out["contact_losses"] = contact_losses(tr.contact)
        out["first_contact_s"] = float(tr.t[np.argmax(tr.contact)]) if tr.contact.any() else None
    if tr.name == "exp1" and len(tr.t):
        out["final_error_rad"] = float(np.max(np.abs(tr.q[-1, j] - tr.pd[-1])))
    return out


def _claim(claims: list, cid: str, statement: str, holds: bool, **measured: Any) -> None:
    claims.append({"id": cid, "statement": statement, "holds": bool(holds), "measured": measured})


def _vib(metrics: dict, variant: str, phase: str, key: str) -> float:
    return metrics[variant].get(phase, {}).get(key, float("nan"))


def evaluate_claims(fig6: dict, results: dict[str, dict[str, dict]]) -> list[dict]:
    """The paper's claims, each with its measured numbers and a verdict."""
    claims: list[dict] = []
    _claim(
        claims,
        "fig6.deadtime",
        "About 6 ms separate v and v_r (Fig. 6(c), (d)).",
        abs(fig6["deadtime_measured_s"] - fig6["deadtime_configured_s"]) < 0.5 * CONTROL_PERIOD,
        measured_s=fig6["deadtime_measured_s"],
        configured_s=fig6["deadtime_configured_s"],
    )
    _claim(
        claims,
        "fig6.acc_limit",
        "v_r tracks v while |dv/dt| < A*, and never changes faster than A* (Fig. 6(a), (b)).",
        fig6["vr_max_rate_rad_s2"] <= FIG6_SLOW_ACC * (1 + 1e-6),
        vr_max_rate=fig6["vr_max_rate_rad_s2"],
        A_star=FIG6_SLOW_ACC,
    )
    _claim(
        claims,
        "fig6.vs_follows_vr",
        "v_s follows v_r (Fig. 6): RMS(v_s - v_r) below 5% of RMS(v).",
        fig6["vs_minus_vr_rms_rad_s"] < 0.05 * fig6["v_rms_rad_s"],
        rms_error=fig6["vs_minus_vr_rms_rad_s"],
        rms_v=fig6["v_rms_rad_s"],
    )
    e1 = results["exp1"]
    for phase, ratio, word in (("A", 1.0, "less"), ("B", MUCH_LESS_RATIO, "much less")):
        for key, label in (("vib_tau_Nm", "f_hat_c"), ("vib_acc_rad_s2", "a")):
            p, s = _vib(e1, "proposed", phase, key), _vib(e1, "simple", phase, key)
            _claim(
                claims,
                f"exp1.{phase}.{label}",
                f"Exp I, Period {phase}: {label} vibrates {word} with cP than with cN (ratio < {ratio}).",
                p < ratio * s,
                proposed=p,
                simple=s,
                ratio=p / s if s else None,
            )
    for variant in ("proposed", "simple"):
        m = e1[variant]
        _claim(
            claims,
            f"exp1.release.{variant}",
            f"Exp I: after the release, {variant} returns smoothly to pd.",
            m["stop_reason"] is None
            and m["final_error_rad"] < RETURN_TOLERANCE
            and _vib(e1, variant, "release", "vib_acc_rad_s2") < RETURN_SMOOTH_VIB,
            final_error_rad=m.get("final_error_rad"),
            release_vib_acc=_vib(e1, variant, "release", "vib_acc_rad_s2"),
            stop_reason=m["stop_reason"],
        )
    e2 = results["exp2"]
    _claim(
        claims,
        "exp2.bounce",
        "Exp II: cN bounces at contact; cP keeps contact.",
        e2["simple"]["contact_losses"] >= 1 and e2["proposed"]["contact_losses"] == 0,
        losses_simple=e2["simple"]["contact_losses"],
        losses_proposed=e2["proposed"]["contact_losses"],
        first_contact_s=e2["proposed"].get("first_contact_s"),
    )
    e3 = results["exp3"]
    p, s = _vib(e3, "proposed", "circle", "vib_tau_Nm"), _vib(e3, "simple", "circle", "vib_tau_Nm")
    _claim(
        claims,
        "exp3.f_hat_c",
        "Exp III: f_hat_c vibrates less with cP than with cN.",
        p < s and e3["proposed"]["stop_reason"] is None,
        proposed=p,
        simple=s,
        ratio=p / s if s else None,
        stop_proposed=e3["proposed"]["stop_reason"],
        stop_simple=e3["simple"]["stop_reason"],
    )
    lin = e2["linear"]
    la = _vib(e2, "linear", "contact", "vib_acc_rad_s2")
    pa = _vib(e2, "proposed", "contact", "vib_acc_rad_s2")
    _claim(
        claims,
        "sec3.4.linear_unstable",
        "Sec. 3.4: plain admittance is unstable or divergent in contact (Exp II).",
        lin["stop_reason"] is not None or la > UNSTABLE_FACTOR * pa,
        vib_acc_linear=la,
        vib_acc_proposed=pa,
        contact_losses_linear=lin.get("contact_losses"),
        stop_reason_linear=lin["stop_reason"],
    )
    return claims


VARIANT_STYLE = {"simple": ("cN", "tab:red"), "proposed": ("cP", "tab:blue"), "linear": ("linear", "tab:gray")}


def _plot_fig6(fig6: dict, path: str) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    p = fig6["panels"]
    for ax, key, title in (
        (axes[0, 0], "a_sine", "(a) sine, A* = 0.1 rad/s^2"),
        (axes[0, 1], "b_parabola", "(b) min(0.5, (t-1)^2/40), A* = 0.1 rad/s^2"),
        (axes[1, 0], "c_step", "(c) step, A* = 10 rad/s^2"),
    ):
        d = p[key]
        ax.plot(d["t"], d["v"], label="v (speedJ)")
        ax.plot(d["t"], d["v_r"], label="v_r (getTargetQd)")
        ax.plot(d["t"], d["v_s"], "--", label="v_s (getActualQd)")
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("[rad/s]")
        ax.legend(fontsize=7)
    d = p["c_step"]
    m = (d["t"] >= 0.08) & (d["t"] <= 0.14)
    ax = axes[1, 1]
    ax.step(d["t"][m] * 1e3, d["v"][m], where="post", label="v")
    ax.step(d["t"][m] * 1e3, d["v_r"][m], where="post", label="v_r")
    ax.plot(d["t"][m] * 1e3, d["v_s"][m], "--", label="v_s")
    ax.set_title(f"(d) enlarged: measured deadtime {fig6['deadtime_measured_s'] * 1e3:.1f} ms")
    ax.set_xlabel("t [ms]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_experiment(traces: dict[str, Trace], path: str, title: str) -> None:
    import matplotlib.pyplot as plt

    first = next(iter(traces.values()))
    joints = list(first.joints)
    show = joints[:3] if len(joints) > 1 else joints
    rows = ["q", "tau", "a"] + (["contact"] if first.name == "exp2" else [])
    fig, axes = plt.subplots(
        len(rows), len(traces), figsize=(5 * len(traces), 2.4 * len(rows)), sharex=True, squeeze=False
    )
    for c, (variant, tr) in enumerate(traces.items()):
        name, color = VARIANT_STYLE[variant]
        ax = axes[0, c]
        for i, jn in enumerate(show):
            ax.plot(tr.t, tr.q[:, jn], label=f"p_s j{jn}")
            if first.name != "exp3":
                ax.plot(tr.t, tr.pd[:, i], "k:", label="p_d")
        ax.set_title(f"{title}: {name}" + (f"\n{tr.stop_reason[:60]}" if tr.stop_reason else ""), fontsize=9)
        ax.set_ylabel("[rad]")
        ax.legend(fontsize=6)
        for i, jn in enumerate(show):
            axes[1, c].plot(tr.t, tr.tau_motor[:, jn], lw=0.6, label=f"f_hat_c j{jn}")
            axes[2, c].plot(tr.t, tr.a_cmd[:, i], lw=0.6, label=f"a j{jn}")
        axes[1, c].set_ylabel("[Nm]")
        axes[2, c].set_ylabel("[rad/s^2]")
        axes[1, c].legend(fontsize=6)
        axes[2, c].legend(fontsize=6)
        if "contact" in rows:
            axes[3, c].plot(tr.t, tr.contact.astype(float), color=color)
            axes[3, c].set_ylabel("contact")
        # shade the periods
        for ax in axes[:, c]:
            edges = np.flatnonzero(tr.phase[1:] != tr.phase[:-1]) + 1
            for e in edges:
                ax.axvline(tr.t[e], color="k", lw=0.5, alpha=0.4)
        axes[-1, c].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def reproduce(
    out_dir: str,
    seed: int = 0,
    variants: tuple[Variant | str, ...] = ("simple", "proposed", "linear"),
    verbose: bool = True,
    plant: dict[str, Any] | None = None,
) -> dict:
    """Run everything, write the figures and claims.json into ``out_dir``; return the claims document.

    ``plant``: env kwargs of a plant config (``jerkadm identify``): ``deadtime`` (s) and ``overrides``
    (ExperimentConfig fields such as ``current_noise_std``), applied to Fig. 6 and every experiment.
    """
    plant = dict(plant or {})
    overrides = {**plant.get("overrides", {}), **({"deadtime": plant["deadtime"]} if "deadtime" in plant else {})}
    import matplotlib

    matplotlib.use("Agg")
    os.makedirs(out_dir, exist_ok=True)
    log = print if verbose else (lambda *a, **k: None)
    log("Fig. 6: speedJ, deadtime and acceleration limit ...")
    fig6 = measure_fig6(overrides.get("deadtime", DEFAULT_DEADTIME))
    _plot_fig6(fig6, os.path.join(out_dir, "fig6.png"))
    results: dict[str, dict[str, dict]] = {}
    figure_names = {
        "exp1": ("fig8_exp1.png", "Exp I"),
        "exp2": ("fig9_exp2.png", "Exp II"),
        "exp3": ("fig10_exp3.png", "Exp III"),
    }
    for name, (fname, title) in figure_names.items():
        traces: dict[str, Trace] = {}
        for variant in variants:
            log(f"{title} with {VARIANT_STYLE[variant][0]} ...")
            traces[variant] = run_experiment(name, Variant(variant), seed=seed, **overrides)
        results[name] = {v: experiment_metrics(tr) for v, tr in traces.items()}
        _plot_experiment(traces, os.path.join(out_dir, fname), title)
    claims = evaluate_claims(fig6, results)
    doc = {
        "metric": {
            "vibration": (
                f"RMS of the signal's content above {CHATTER_CUTOFF_HZ:g} Hz (band_rms, Parseval on the FFT "
                "of each period), summed over the controlled joints"
            ),
            "vib_tau_Nm": "of f_hat_c = k_c c, the motor torque estimate (Nm)",
            "vib_acc_rad_s2": "of a_k, the commanded acceleration (rad/s^2)",
            "contact_losses": "times contact with the pole was lost after first contact (gaps >= 2 ticks)",
        },
        "seed": seed,
        "plant": overrides,
        "fig6": {k: v for k, v in fig6.items() if k != "panels"},
        "experiments": results,
        "claims": claims,
        "all_hold": all(c["holds"] for c in claims),
    }
    with open(os.path.join(out_dir, "claims.json"), "w") as fh:
        json.dump(doc, fh, indent=2, default=float)
    for c in claims:
        log(f"  [{'ok' if c['holds'] else 'NOT REPRODUCED'}] {c['id']}: {c['statement']}")
    log(f"wrote {out_dir}/fig6.png, fig8_exp1.png, fig9_exp2.png, fig10_exp3.png, claims.json")
    return doc
