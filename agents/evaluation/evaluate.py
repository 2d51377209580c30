"""Evaluate trained tuners and the fixed baselines on held-out seeds.

    jerkadm evaluate --run runs/NAME [--run ...] [--best-fixed FILE.json]
                     [--env jerkadm/PoleContact-v0 ...] [--episodes 20] [--out DIR]
                     [--suite ood] [--preference 0 0.25 0.5 0.75 1]

``--suite ood`` plays every policy under each condition of ``SUITES["ood"]``
(outside the training randomisation: deadtime 9 ms, the pole at 2.5x and 0.3x
the scene's 5e4 N/m, a 5000 N/m grasp) and writes ``suite_ood.md`` (return,
protective stops, the first run's paired difference to each other policy); given
``--best-fixed`` files of several envs (a general tuner's), each condition plays
the one searched on its env.
``--preference W ...`` plays the runs at each w (env kwarg ``preference``),
each ``--best-fixed`` file at the w it was searched at, Table 1 and cN once
(their costs do not depend on w), and draws ``front.png``. A run trained on
another observation layout than the env's is refused with the mismatch
named (:class:`ObservationLayoutError`), never evaluated.

Every policy (trained or baseline) plays the same episodes: each env id
with the evaluation seeds ``EVAL_SEEDS`` (held out from training). Metrics
per episode:

- ``return``: the env's total reward;
- ``vibration``: mean per-step vibration cost (-reward_vibration; lower is
  better), and ``vib_tau_Nm``, its f_hat_c part;
- ``responsiveness``: mean per-step responsiveness cost
  (-reward_responsiveness; lower is better), and ``resp_err_rad``;
- ``bounces``: contact losses with the pole after first contact;
- ``stops``: 1 if a protective stop ended the episode; ``diverged`` likewise.

Output (in ``--out``): ``results.csv`` (one row per episode), ``summary.csv``
and ``summary.md`` (mean and 95% bootstrap interval per policy and env),
``paired.md`` (per-seed differences of return between every two policies),
``traces_<env>.png`` (f_hat_c and a over one episode, one line per policy,
like Figs. 8-10) and ``pareto.png`` (vibration against responsiveness, with
the Pareto front).
"""

from __future__ import annotations

import csv
import dataclasses
import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np

import jerkadm_env  # noqa: F401
from jerkadm_env.control.status import Status
from jerkadm_env.envs import EVAL_SEEDS
from jerkadm_env.metrics import contact_losses
from jerkadm_env.tasks.task import TASKS

from ..training.runs import ObservationLayoutError, TrainedPolicy, load_run, load_shipped  # noqa: F401  (re-exported)

if TYPE_CHECKING:
    from jerkadm_env.envs.tuning_env import JerkAdmittanceTuningEnv

__all__ = [
    "TrainedPolicy",
    "evaluate",
    "summarize",
    "paired_differences",
    "write_outputs",
    "load_run",
    "load_shipped",
    "SUITES",
    "evaluate_suite",
    "own_best_fixed",
    "suite_table",
    "evaluate_front",
    "plot_front",
    "ObservationLayoutError",
]

METRICS = ("return", "vibration", "responsiveness", "vib_tau_Nm", "resp_err_rad", "bounces", "stops", "diverged")
#: Bootstrap resamples for the 95% intervals (seeded).
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0


@dataclasses.dataclass
class Episode:
    policy: str
    env_id: str
    seed: int
    values: dict[str, float]
    trace: Any = None


def run_episode(policy, env_id: str, seed: int, *, env_kwargs: dict | None = None, keep_trace: bool = False) -> Episode:
    """Play one episode of ``policy`` on ``env_id`` from ``reset(seed=seed)``."""
    kwargs = {**(env_kwargs or {}), **getattr(policy, "env_kwargs", {}), "record_trace": True}
    env = gym.make(env_id, disable_env_checker=True, **kwargs)
    if hasattr(policy, "check_env"):
        policy.check_env(env)  # never evaluate a model on an observation it was not trained on
    obs, _ = env.reset(seed=seed)
    ret, vib, resp, vib_tau, resp_err, steps = 0.0, 0.0, 0.0, 0.0, 0.0, 0
    status = Status.OK
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, r, term, trunc, info = env.step(action)
        ret += cast(float, r)  # Env.step declares the reward SupportsFloat; the tuning env's is a float
        vib -= info["reward_vibration"]
        resp -= info["reward_responsiveness"]
        vib_tau += info["vib_tau_Nm"]
        resp_err += info["resp_err_rad"]
        steps += 1
        if term or trunc:
            status = Status(info["status"])
            break
    trace = cast("JerkAdmittanceTuningEnv", env.unwrapped).episode_trace()  # the jerkadm envs all are
    env.close()
    values = {
        "return": ret,
        "vibration": vib / steps,
        "responsiveness": resp / steps,
        "vib_tau_Nm": vib_tau / steps,
        "resp_err_rad": resp_err / steps,
        "bounces": float(contact_losses(trace.contact)) if TASKS[trace.name].contact_task else 0.0,
        "stops": float(status == Status.PROTECTIVE_STOP),
        "diverged": float(status.is_divergence),
        "steps": float(steps),
    }
    return Episode(getattr(policy, "name", type(policy).__name__), env_id, seed, values, trace if keep_trace else None)


def evaluate(
    policies: Sequence,
    env_ids: Sequence[str],
    seeds: Sequence[int] = EVAL_SEEDS,
    *,
    trace_seed: int | None = None,
    env_kwargs: dict | None = None,
    verbose: bool = True,
) -> list[Episode]:
    """Every policy on every env id and seed; keeps the trace of ``trace_seed`` (default: the first seed).

    ``env_kwargs`` go to every env (a policy's own ``env_kwargs``, such as
    the Linear baseline's variant, are applied on top), so that all policies
    play the same episodes with the same reward.
    """
    trace_seed = seeds[0] if trace_seed is None else trace_seed
    episodes = []
    for env_id in env_ids:
        for pol in policies:
            for seed in seeds:
                episodes.append(
                    run_episode(pol, env_id, int(seed), env_kwargs=env_kwargs, keep_trace=int(seed) == trace_seed)
                )
            if verbose:
                mine = [e for e in episodes if e.policy == pol.name and e.env_id == env_id]
                print(
                    f"  evaluated {pol.name:>12} on {env_id}: mean return "
                    f"{np.mean([e.values['return'] for e in mine]):.2f} over {len(mine)} episodes",
                    flush=True,
                )
    return episodes


def bootstrap_ci(x: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    """95% percentile-bootstrap interval of the mean."""
    x = np.asarray(x, dtype=float)
    if len(x) < 2 or np.all(x == x[0]):
        return float(np.mean(x)), float(np.mean(x))
    means = rng.choice(x, size=(BOOTSTRAP_RESAMPLES, len(x)), replace=True).mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def summarize(episodes: Sequence[Episode]) -> list[dict[str, Any]]:
    """Mean and 95% interval of each metric per (policy, env)."""
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    rows = []
    keys = list(dict.fromkeys((e.policy, e.env_id) for e in episodes))
    for pol, env_id in keys:
        mine = [e for e in episodes if e.policy == pol and e.env_id == env_id]
        row: dict[str, Any] = {"policy": pol, "env": env_id, "episodes": len(mine)}
        for m in METRICS:
            vals = np.array([e.values[m] for e in mine])
            lo, hi = bootstrap_ci(vals, rng)
            row[m] = float(vals.mean())
            row[f"{m}_lo"], row[f"{m}_hi"] = lo, hi
        rows.append(row)
    return rows


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The summary as a markdown table: mean [95% interval]."""
    cols = ("return", "vibration", "responsiveness", "bounces", "stops")
    head = "| env | policy | " + " | ".join(cols) + " |\n|---|---|" + "---|" * len(cols) + "\n"
    lines = []
    for r in rows:
        cells = [f"{r[c]:.2f} [{r[c + '_lo']:.2f}, {r[c + '_hi']:.2f}]" for c in cols]
        lines.append(f"| {r['env'].split('/', 1)[-1]} | {r['policy']} | " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def paired_differences(episodes: Sequence[Episode], metric: str = "return") -> list[dict[str, Any]]:
    """For each env and each pair of policies: the mean per-seed difference of ``metric``.

    The difference is first minus second, on the same seeds; with it, its 95% bootstrap
    interval and on how many seeds the first was higher.
    """
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    rows = []
    for env_id in dict.fromkeys(e.env_id for e in episodes):
        by: dict[str, dict[int, float]] = {}
        for e in episodes:
            if e.env_id == env_id:
                by.setdefault(e.policy, {})[e.seed] = e.values[metric]
        names = list(by)
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                seeds = sorted(set(by[a]) & set(by[b]))
                d = np.array([by[a][s] - by[b][s] for s in seeds])
                lo, hi = bootstrap_ci(d, rng)
                rows.append(
                    {
                        "env": env_id,
                        "policy": a,
                        "versus": b,
                        "metric": metric,
                        "mean_difference": float(d.mean()),
                        "lo": lo,
                        "hi": hi,
                        "higher_on": int((d > 0).sum()),
                        "seeds": len(seeds),
                    }
                )
    return rows


def paired_table(rows: Sequence[dict[str, Any]]) -> str:
    """Paired differences as markdown."""
    out = "| env | policy | versus | mean difference of return [95%] | higher on |\n|---|---|---|---|---|\n"
    for r in rows:
        out += (
            f"| {r['env'].split('/', 1)[-1]} | {r['policy']} | {r['versus']} | {r['mean_difference']:+.2f} "
            f"[{r['lo']:+.2f}, {r['hi']:+.2f}] | {r['higher_on']}/{r['seeds']} seeds |\n"
        )
    return out


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated in (minimise x, minimise y), sorted by x."""
    idx = []
    for i, p in enumerate(points):
        dominated = np.any(np.all(points <= p, axis=1) & np.any(points < p, axis=1))
        if not dominated:
            idx.append(i)
    return np.array(sorted(idx, key=lambda i: points[i, 0]), dtype=int)


def _file_label(env_id: str) -> str:
    """A file-name part for an env id or a suite condition (letters, digits, '-', '_', '.')."""
    import re

    return re.sub(r"[^A-Za-z0-9._-]+", "_", env_id.split("/", 1)[-1]).strip("_")


def write_outputs(episodes: Sequence[Episode], out_dir: str) -> list[dict[str, Any]]:
    """Write results.csv, summary.csv, summary.md, traces_*.png and pareto.png; return the summary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "results.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["policy", "env", "seed", *METRICS, "steps"])
        for e in episodes:
            w.writerow([e.policy, e.env_id, e.seed, *[e.values[m] for m in METRICS], e.values["steps"]])
    rows = summarize(episodes)
    with open(os.path.join(out_dir, "summary.csv"), "w", newline="") as fh:
        dw = csv.DictWriter(fh, fieldnames=list(rows[0]))
        dw.writeheader()
        dw.writerows(rows)
    with open(os.path.join(out_dir, "summary.md"), "w") as fh:
        fh.write(markdown_table(rows))
    with open(os.path.join(out_dir, "paired.md"), "w") as fh:
        fh.write(paired_table(paired_differences(episodes)))

    for env_id in dict.fromkeys(e.env_id for e in episodes):
        traced = [e for e in episodes if e.env_id == env_id and e.trace is not None]
        if not traced:
            continue
        fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
        for e in traced:
            tr = e.trace
            j0 = tr.joints[0]
            axes[0].plot(tr.t, tr.q[:, j0], lw=0.8, label=e.policy)
            axes[1].plot(tr.t, tr.tau_motor[:, j0], lw=0.6, label=e.policy)
            axes[2].plot(tr.t, tr.a_cmd[:, 0], lw=0.6, label=e.policy)
        axes[0].set_ylabel(f"p_s joint {traced[0].trace.joints[0]} [rad]")
        axes[1].set_ylabel("f_hat_c [Nm]")
        axes[2].set_ylabel("a [rad/s^2]")
        axes[2].set_xlabel("t [s]")
        axes[0].set_title(f"{env_id}, seed {traced[0].seed}")
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, f"traces_{_file_label(env_id)}.png"), dpi=100)
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 5))
    pts = np.array([[r["responsiveness"], r["vibration"]] for r in rows])
    for r in rows:
        ax.errorbar(
            r["responsiveness"],
            r["vibration"],
            xerr=[[r["responsiveness"] - r["responsiveness_lo"]], [r["responsiveness_hi"] - r["responsiveness"]]],
            yerr=[[r["vibration"] - r["vibration_lo"]], [r["vibration_hi"] - r["vibration"]]],
            fmt="o",
            capsize=3,
            label=f"{r['policy']} ({r['env'].split('/', 1)[-1]})",
        )
    front = pareto_front(pts)
    ax.plot(pts[front, 0], pts[front, 1], "k--", lw=1, label="Pareto front")
    ax.set_xlabel("responsiveness cost per step (lower is better)")
    ax.set_ylabel("vibration cost per step (lower is better)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "pareto.png"), dpi=110)
    plt.close(fig)
    return rows


# ------------------------------------------------------------------ suites
@dataclasses.dataclass(frozen=True)
class Condition:
    """One evaluation condition: an env id and the env kwargs that make it (on top of the common ones)."""

    label: str
    env_id: str
    env_kwargs: dict


#: Named suites for ``jerkadm evaluate --suite``. ``ood``: outside the training randomisation
#: (deadtime 4-8 ms, pole 0.4-2 x nominal, grasp 2000-4000 N/m, servo 15-40 Hz, friction 0.5-2 x),
#: each with the rest randomised as in training.
SUITES: dict[str, tuple[Condition, ...]] = {
    "ood": (
        Condition("PoleContact deadtime 9 ms", "jerkadm/PoleContact-v0", {"deadtime": 0.009}),
        Condition("PoleContact deadtime 12 ms", "jerkadm/PoleContact-v0", {"deadtime": 0.012}),
        Condition("PoleContact servo 10 Hz", "jerkadm/PoleContact-v0", {"overrides": {"servo_bandwidth": 10.0}}),
        Condition(
            "PoleContact friction 3x",
            "jerkadm/PoleContact-v0",
            {"overrides": {"coulomb_scale": 3.0, "viscous_scale": 3.0}},
        ),
        Condition(
            "HandGuide friction 3x", "jerkadm/HandGuide-v0", {"overrides": {"coulomb_scale": 3.0, "viscous_scale": 3.0}}
        ),
        Condition(
            "PoleContact pole 2.5x (1.25e5 N/m)", "jerkadm/PoleContact-v0", {"overrides": {"pole_stiffness_scale": 2.5}}
        ),
        Condition(
            "PoleContact pole 0.3x (1.5e4 N/m)", "jerkadm/PoleContact-v0", {"overrides": {"pole_stiffness_scale": 0.3}}
        ),
        Condition("HandGuide grasp 5000 N/m", "jerkadm/HandGuide-v0", {"overrides": {"grasp_stiffness": 5000.0}}),
    ),
}


def _merge_kwargs(common: dict | None, extra: dict) -> dict:
    """``common`` env kwargs with ``extra`` on top; their ``overrides`` dicts are merged, not replaced."""
    out = {**(common or {}), **extra}
    if "overrides" in (common or {}) and "overrides" in extra:
        assert common is not None  # it holds "overrides"
        out["overrides"] = {**common["overrides"], **extra["overrides"]}
    return out


def own_best_fixed(policies: Sequence, env_id: str) -> list:
    """``policies`` without the BestFixed searched on other envs, where one searched on ``env_id`` is among them.

    Several BestFixed (a general tuner's, one per task) share the name "BestFixed": each condition
    compares the tuner with the one searched on its own env. A lone BestFixed plays every condition.
    """
    searched = [getattr(p, "searched_on", None) for p in policies]
    if env_id not in searched:
        return list(policies)
    return [p for p, on in zip(policies, searched, strict=True) if on is None or on == env_id]


def evaluate_suite(
    policies: Sequence,
    suite: str,
    seeds: Sequence[int] = EVAL_SEEDS,
    *,
    env_kwargs: dict | None = None,
    verbose: bool = True,
) -> list[Episode]:
    """Every policy under every condition of ``SUITES[suite]``.

    Where BestFixed results of several envs are given, each condition plays the one searched on its
    env (:func:`own_best_fixed`). Each episode's ``env_id`` becomes ``"<env id> [<condition>]"``,
    so the tables keep the conditions apart.

    Raises:
        ValueError: an unknown suite (the message lists the known ones).
    """
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; known suites: {sorted(SUITES)}")
    episodes = []
    for cond in SUITES[suite]:
        kwargs = _merge_kwargs(env_kwargs, cond.env_kwargs)
        for e in evaluate(
            own_best_fixed(policies, cond.env_id), [cond.env_id], seeds, env_kwargs=kwargs, verbose=verbose
        ):
            e.env_id = f"{cond.env_id} [{cond.label}]"
            episodes.append(e)
    return episodes


def suite_table(episodes: Sequence[Episode], tuner: str | None = None) -> str:
    """Per condition and policy: return, protective stops (count of episodes).

    With ``tuner``, also its paired difference of return to each other policy.
    """
    rows = summarize(episodes)
    out = "| condition | policy | return [95%] | stopped episodes | tuner − policy, return [95%] |\n|---|---|---|---|---|\n"
    paired = {(r["env"], r["versus"]): r for r in paired_differences(episodes) if r["policy"] == tuner}
    for r in rows:
        stops = int(round(r["stops"] * r["episodes"]))
        d = paired.get((r["env"], r["policy"]))
        cell = (
            f"{d['mean_difference']:+.2f} [{d['lo']:+.2f}, {d['hi']:+.2f}] ({d['higher_on']}/{d['seeds']})" if d else ""
        )
        out += (
            f"| {r['env'].split('/', 1)[-1]} | {r['policy']} | {r['return']:.2f} [{r['return_lo']:.2f}, {r['return_hi']:.2f}] "
            f"| {stops}/{r['episodes']} | {cell} |\n"
        )
    return out


# ------------------------------------------------------------------ preference front
#: The weights w the front is evaluated at.
FRONT_WEIGHTS = (0.0, 0.25, 0.5, 0.75, 1.0)


def evaluate_front(
    tuners: Sequence,
    best_fixed: Mapping[float, Any],
    fixed_points: Sequence,
    env_id: str,
    weights: Sequence[float] = FRONT_WEIGHTS,
    seeds: Sequence[int] = EVAL_SEEDS,
    *,
    env_kwargs: dict | None = None,
    verbose: bool = True,
) -> list[Episode]:
    """The tuners at each ``preference`` w, the BestFixed searched at w and the w-free fixed points.

    A tuner's label gets `` w=<w>``; the BestFixed at w is ``best_fixed[w]``, if any; the fixed points
    are Table 1 and cN (their costs do not depend on w).
    """
    from jerkadm_env.envs.tuning_env import check_preference

    episodes: list[Episode] = []
    for w in weights:
        w = cast(float, check_preference(float(w)))  # a float in, a float out
        kwargs = {**(env_kwargs or {}), "preference": w}
        pols = list(tuners) + ([best_fixed[w]] if w in best_fixed else [])
        for e in evaluate(pols, [env_id], seeds, env_kwargs=kwargs, verbose=verbose):
            e.policy = f"{e.policy} w={w:g}"
            episodes.append(e)
    if fixed_points:
        episodes += evaluate(
            fixed_points, [env_id], seeds, env_kwargs={**(env_kwargs or {}), "preference": 0.5}, verbose=verbose
        )
    return episodes


def plot_front(rows: Sequence[dict[str, Any]], path: str) -> None:
    """Plot vibration cost against responsiveness cost (mean and 95% interval).

    One line per family of ``<name> w=<w>`` policies, the others as points.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 5))
    families: dict[str, list] = {}
    for r in rows:
        name, _, w = r["policy"].rpartition(" w=")
        families.setdefault(name if name else r["policy"], []).append((float(w) if name else None, r))
    for name, members in families.items():
        members.sort(key=lambda m: -1.0 if m[0] is None else m[0])
        x = [m[1]["responsiveness"] for m in members]
        y = [m[1]["vibration"] for m in members]
        xerr = [
            [m[1]["responsiveness"] - m[1]["responsiveness_lo"] for m in members],
            [m[1]["responsiveness_hi"] - m[1]["responsiveness"] for m in members],
        ]
        yerr = [
            [m[1]["vibration"] - m[1]["vibration_lo"] for m in members],
            [m[1]["vibration_hi"] - m[1]["vibration"] for m in members],
        ]
        line = ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt="o-" if len(members) > 1 else "s", capsize=3, label=name)
        for w, r in members:
            if w is not None:
                ax.annotate(
                    f"w={w:g}",
                    (r["responsiveness"], r["vibration"]),
                    fontsize=7,
                    color=line[0].get_color(),
                    xytext=(3, 3),
                    textcoords="offset points",
                )
    ax.set_xlabel("responsiveness cost per step (lower is better)")
    ax.set_ylabel("vibration cost per step (lower is better)")
    ax.set_title("preference front: w weights vibration, 1 - w responsiveness")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from ..common.errors import CliParser, UsageError, positive_int
    from ..training.validate import check_env_config, check_file, check_run_dir, json_dict
    from .policies import BASELINES, BestFixed

    p = CliParser(prog="jerkadm evaluate", description="Evaluate tuners and baselines on held-out seeds.")
    p.add_argument(
        "--run",
        action="append",
        default=[],
        help="a training run directory (repeatable); it holds pickles: load only runs you trust",
    )
    p.add_argument("--best-fixed", action="append", default=[], help="a tune-fixed result JSON (repeatable)")
    p.add_argument("--env", action="append", default=[], help="env id (repeatable; default: the runs' env)")
    p.add_argument(
        "--episodes", type=positive_int, default=len(EVAL_SEEDS), help=f"seeds from EVAL_SEEDS (max {len(EVAL_SEEDS)})"
    )
    p.add_argument("--no-baselines", action="store_true")
    p.add_argument("--env-kwargs", default=None, help="JSON dict for every env (default: the first run's env_kwargs)")
    p.add_argument(
        "--suite",
        choices=sorted(SUITES),
        default=None,
        help="evaluate under a named suite of conditions instead of --env (ood: outside the training randomisation)",
    )
    p.add_argument(
        "--preference",
        type=float,
        nargs="+",
        default=None,
        metavar="W",
        help="evaluate the runs at these w in [0, 1] and draw the front (front.png); a --best-fixed file "
        "searched at a w (its env_kwargs' preference) joins that w",
    )
    p.add_argument("--out", default="out/evaluate")
    args = p.parse_args(argv)
    if args.episodes > len(EVAL_SEEDS):
        raise UsageError(f"--episodes must be in 1..{len(EVAL_SEEDS)}, got {args.episodes}")
    common = json_dict(args.env_kwargs, "--env-kwargs") if args.env_kwargs is not None else None
    for run in args.run:
        check_run_dir(run)
    for path in args.best_fixed:
        check_file(path, "--best-fixed file")
    try:
        runs = [load_run(r) for r in args.run]
    except ObservationLayoutError as exc:
        raise UsageError(str(exc)) from exc
    if args.preference is not None:
        return _main_front(args, runs, common)
    policies: list[Any] = list(runs)  # TrainedPolicy and FixedPolicy ones, used alike (predict, env_kwargs)
    policies += [BestFixed.load(f) for f in args.best_fixed]
    if not args.no_baselines:
        policies += [make() for make in BASELINES.values()]
    if not policies:
        raise UsageError("nothing to evaluate: give --run or --best-fixed, or leave out --no-baselines")
    envs = (
        args.env
        or sorted({pol.env_id for pol in policies if getattr(pol, "env_id", None)})
        or ["jerkadm/PoleContact-v0"]
    )
    if common is None:
        common = _run_kwargs(runs)
    seeds = EVAL_SEEDS[: args.episodes]
    try:
        if args.suite:
            episodes = evaluate_suite(policies, args.suite, seeds, env_kwargs=common)
        else:
            for env_id in envs:
                check_env_config(env_id, common)
            episodes = evaluate(policies, envs, seeds, env_kwargs=common)
    except ObservationLayoutError as exc:
        raise UsageError(str(exc)) from exc
    rows = write_outputs(episodes, args.out)
    _write_provenance(args.out, argv, common)
    print(markdown_table(rows))
    if args.suite:
        table = suite_table(episodes, tuner=runs[0].name if runs else None)
        with open(os.path.join(args.out, f"suite_{args.suite}.md"), "w") as fh:
            fh.write(table)
        print(table)
    print(
        f"wrote {args.out}/summary.md, summary.csv, results.csv, traces_*.png, pareto.png"
        + (f", suite_{args.suite}.md" if args.suite else "")
    )
    return 0


def _write_provenance(out_dir: str, argv: list[str] | None, env_kwargs: dict | None) -> None:
    """``command.json``: the command line, the env kwargs and the commit the outputs came from."""
    import json
    import sys

    from ..common.provenance import git_commit

    with open(os.path.join(out_dir, "command.json"), "w") as fh:
        json.dump(
            {
                "command": "jerkadm evaluate " + " ".join(sys.argv[2:] if argv is None else argv),
                "env_kwargs": env_kwargs,
                "commit": git_commit(),
            },
            fh,
            indent=1,
        )


def _run_kwargs(runs: Sequence[TrainedPolicy]) -> dict:
    """The first run's env kwargs, with the draws and the preference it was trained with."""
    return runs[0].run_kwargs() if runs else {}


def _main_front(args, runs: Sequence[TrainedPolicy], common: dict | None) -> int:
    """``evaluate --preference W ...``: the runs at each w, BestFixed files at their own w, Table 1 and cN."""
    import json

    from jerkadm_env.envs.tuning_env import check_preference

    from ..common.errors import UsageError
    from .policies import BestFixed, SimpleJerk, Table1

    try:
        weights = [cast(float, check_preference(w)) for w in args.preference]  # argparse's floats: floats back
    except ValueError as exc:
        raise UsageError(f"--preference: {exc}") from exc
    best: dict[float, Any] = {}
    for path in args.best_fixed:
        with open(path) as fh:
            w = (json.load(fh).get("env_kwargs") or {}).get("preference")
        if not isinstance(w, (int, float)):
            raise UsageError(f"{path}: a BestFixed for the front must be searched at a preference w (env_kwargs)")
        bf = BestFixed.load(path)
        bf.env_kwargs = {k: v for k, v in bf.env_kwargs.items() if k != "preference"}
        best[float(w)] = bf
    env_id = (args.env or [runs[0].env_id if runs else "jerkadm/PoleContact-v0"])[0]
    kwargs = {k: v for k, v in (common if common is not None else _run_kwargs(runs)).items() if k != "preference"}
    points = [] if args.no_baselines else [Table1(), SimpleJerk()]
    try:
        episodes = evaluate_front(runs, best, points, env_id, weights, EVAL_SEEDS[: args.episodes], env_kwargs=kwargs)
    except ObservationLayoutError as exc:
        raise UsageError(str(exc)) from exc
    rows = write_outputs(episodes, args.out)
    _write_provenance(args.out, None, kwargs)
    plot_front(rows, os.path.join(args.out, "front.png"))
    print(markdown_table(rows))
    print(f"wrote {args.out}/summary.md, summary.csv, results.csv, front.png")
    return 0
