"""``jerkadm headroom``: how much a tuner could gain over the best constant setting, episode by episode.

    jerkadm headroom --env jerkadm/PoleContact-v0 --seeds 20 --run runs/NAME --best-fixed runs/NAME/best_fixed.json

For each held-out seed (the first K of ``EVAL_SEEDS``) an Optuna search (TPE) finds the best
*constant* parameters for that very episode: the per-episode oracle, the most any fixed
setting could earn there, knowing the episode in advance. An episode is a deterministic
function of its seed and the actions, so the oracle's return is exact, not an estimate. Its
first trials are Table 1 and (when given) BestFixed, so the oracle is never below either.

Beside it: BestFixed (one constant setting for all episodes, chosen on training episodes),
Table 1 and the tuner (which may change the parameters every 0.1 s, and so may beat the
oracle). The captured fraction is (tuner - BestFixed) / (oracle - BestFixed), per seed and
pooled (sum over seeds of the numerator over the sum of the denominator); 1 means the tuner
earns all that per-episode tuning of constants could, above 1 more (it adapts within the
episode), below 0 less than BestFixed.

Writes ``headroom.json`` (per seed: every return, the oracle's parameters, the fractions) and
``headroom.md`` (the table) into ``--out``.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["oracle_search", "headroom", "headroom_table", "DEFAULT_TRIALS"]

#: Optuna trials per episode of the oracle search.
DEFAULT_TRIALS = 96
#: Trials played side by side in one vector env.
ORACLE_BATCH = 8
#: Below this gain (return units) of the oracle over BestFixed the captured fraction is undefined (None).
MIN_GAIN = 1e-6


def oracle_search(
    env_id: str,
    seed: int,
    trials: int = DEFAULT_TRIALS,
    *,
    env_kwargs: dict | None = None,
    first: Sequence[np.ndarray] = (),
    sampler_seed: int = 0,
    venv=None,
    batch: int = ORACLE_BATCH,
) -> dict[str, Any]:
    """The best constant action for the single episode ``reset(seed=seed)`` of ``env_id``.

    Args:
        trials: trials of the search (at least ``len(first)``).
        first: actions tried first (e.g. Table 1, BestFixed).
        sampler_seed: TPE's seed.
        venv: a vector env of ``batch`` sub-envs to play the trials in (made here if None).

    Returns:
        dict: ``return`` (the best), ``action``, ``trials``, ``env_steps``.
    """
    import optuna

    from .best_fixed import action_space_of, make_batch_env, play_batch, quiet_optuna

    quiet_optuna()
    space = action_space_of(env_id, env_kwargs or {})
    names = list(space)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=sampler_seed))
    for a in first:
        study.enqueue_trial({k: float(v) for k, v in zip(names, np.asarray(a, dtype=np.float64), strict=True)})
    own = venv is None
    venv = make_batch_env(env_id, batch, env_kwargs) if own else venv
    steps = 0
    try:
        done = 0
        while done < max(trials, len(first)):
            n = min(venv.num_envs, max(trials, len(first)) - done)
            asked = [study.ask(space) for _ in range(n)]
            actions = np.array([[t.params[k] for k in names] for t in asked], dtype=np.float32)
            returns, played = play_batch(venv, actions, np.full((n, 1), int(seed)))
            for t, r in zip(asked, returns[:, 0], strict=True):
                study.tell(t, float(r))
            steps += int(played.sum())
            done += n
    finally:
        if own:
            venv.close()
    best = study.best_trial
    assert best.value is not None  # the best trial is a COMPLETE one: it has a value
    return {
        "return": float(best.value),
        "action": [float(best.params[k]) for k in names],
        "trials": len(study.trials),
        "env_steps": steps,
    }


def headroom(
    env_id: str,
    seeds: Sequence[int],
    *,
    tuner=None,
    best_fixed=None,
    trials: int = DEFAULT_TRIALS,
    env_kwargs: dict | None = None,
    sampler_seed: int = 0,
    verbose: bool = True,
) -> dict[str, Any]:
    """The oracle, BestFixed, Table 1 and the tuner on each of ``seeds``; the captured fractions.

    Args:
        tuner: a policy with ``predict`` (e.g. :func:`agents.evaluation.evaluate.load_run`), or None.
        best_fixed: a :class:`agents.search.best_fixed.BestFixed`, or None.

    Returns:
        dict with ``per_seed`` rows (seed, oracle, BestFixed, Table1, tuner returns, tuner - oracle,
        the captured fraction), ``pooled_fraction``, the oracle's env steps and the wall time.
    """
    from ..evaluation.evaluate import evaluate
    from ..evaluation.policies import Table1
    from .best_fixed import make_batch_env

    t0 = time.time()
    kwargs = dict(env_kwargs or {})
    table1 = Table1(bool(kwargs.get("per_joint", False)))
    fixed = [table1] + ([best_fixed] if best_fixed is not None else [])
    policies = fixed + ([tuner] if tuner is not None else [])
    episodes = evaluate(policies, [env_id], seeds, env_kwargs=kwargs, verbose=False)
    ret = {(e.policy, e.seed): e.values["return"] for e in episodes}
    venv = make_batch_env(env_id, ORACLE_BATCH, kwargs)
    rows = []
    try:
        for seed in seeds:
            oracle = oracle_search(
                env_id,
                int(seed),
                trials,
                env_kwargs=kwargs,
                first=[p.action for p in fixed],
                sampler_seed=sampler_seed,
                venv=venv,
            )
            row: dict[str, Any] = {
                "seed": int(seed),
                "oracle": oracle["return"],
                "oracle_action": oracle["action"],
                "oracle_env_steps": oracle["env_steps"],
                "Table1": ret[(table1.name, seed)],
            }
            if best_fixed is not None:
                row["BestFixed"] = ret[(best_fixed.name, seed)]
            if tuner is not None:
                row["tuner"] = ret[(tuner.name, seed)]
                row["tuner_minus_oracle"] = row["tuner"] - row["oracle"]
            if best_fixed is not None and tuner is not None:
                gain = row["oracle"] - row["BestFixed"]
                row["captured_fraction"] = (row["tuner"] - row["BestFixed"]) / gain if gain > MIN_GAIN else None
            rows.append(row)
            if verbose:
                print(
                    "  headroom: "
                    + ", ".join(
                        f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in row.items()
                        if k != "oracle_action"
                    ),
                    flush=True,
                )
    finally:
        venv.close()
    out: dict[str, Any] = {
        "env_id": env_id,
        "env_kwargs": kwargs,
        "seeds": [int(s) for s in seeds],
        "trials_per_seed": trials,
        "per_seed": rows,
        "oracle_env_steps": int(sum(r["oracle_env_steps"] for r in rows)),
        "seconds": round(time.time() - t0, 1),
    }
    if best_fixed is not None and tuner is not None:
        gain = sum(r["oracle"] - r["BestFixed"] for r in rows)
        out["pooled_fraction"] = sum(r["tuner"] - r["BestFixed"] for r in rows) / gain if gain > MIN_GAIN else None
        out["tuner_above_oracle_on"] = int(sum(r["tuner_minus_oracle"] > 0 for r in rows))
    return out


def headroom_table(doc: dict[str, Any]) -> str:
    """The per-seed table (returns, tuner - oracle, captured fraction) and the pooled fraction, as markdown."""
    cols = [
        c
        for c in ("oracle", "BestFixed", "Table1", "tuner", "tuner_minus_oracle", "captured_fraction")
        if any(c in r for r in doc["per_seed"])
    ]
    fmt = lambda v: "n/a" if v is None else f"{v:+.2f}" if isinstance(v, float) else str(v)  # noqa: E731
    out = "| seed | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols) + "\n"
    for r in doc["per_seed"]:
        out += f"| {r['seed']} | " + " | ".join(fmt(r.get(c)) for c in cols) + " |\n"
    means = [
        np.mean([r[c] for r in doc["per_seed"]]) if all(isinstance(r.get(c), float) for r in doc["per_seed"]) else None
        for c in cols
    ]
    out += "| mean | " + " | ".join(fmt(None if m is None else float(m)) for m in means) + " |\n"
    if "pooled_fraction" in doc:
        out += (
            f"\npooled captured fraction: {fmt(doc['pooled_fraction'])}; tuner above the oracle on "
            f"{doc['tuner_above_oracle_on']}/{len(doc['per_seed'])} seeds\n"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    from jerkadm_env.envs import EVAL_SEEDS

    from ..common.errors import CliParser, UsageError, positive_int
    from ..evaluation.evaluate import ObservationLayoutError, load_run
    from ..evaluation.policies import BestFixed
    from ..training.validate import check_env_config, check_file, check_run_dir, json_dict

    p = CliParser(prog="jerkadm headroom", description="Per-episode oracle against BestFixed, Table 1 and a tuner.")
    p.add_argument("--env", default="jerkadm/PoleContact-v0")
    p.add_argument(
        "--seeds", type=positive_int, default=len(EVAL_SEEDS), help=f"the first K of EVAL_SEEDS (max {len(EVAL_SEEDS)})"
    )
    p.add_argument("--run", default=None, help="a training run directory (it holds pickles: only runs you trust)")
    p.add_argument("--best-fixed", default=None, help="a tune-fixed result JSON")
    p.add_argument(
        "--trials", type=positive_int, default=DEFAULT_TRIALS, help="oracle trials per seed (default %(default)s)"
    )
    p.add_argument("--env-kwargs", default=None, help="JSON dict (default: the run's env_kwargs)")
    p.add_argument("--seed", type=int, default=0, help="the oracle sampler's seed")
    p.add_argument("--out", default="out/headroom")
    args = p.parse_args(argv)
    if args.seeds > len(EVAL_SEEDS):
        raise UsageError(f"--seeds must be in 1..{len(EVAL_SEEDS)}, got {args.seeds}")
    tuner = None
    if args.run:
        check_run_dir(args.run)
        try:
            tuner = load_run(args.run)
        except ObservationLayoutError as exc:
            raise UsageError(str(exc)) from exc
    bf = None
    if args.best_fixed:
        check_file(args.best_fixed, "--best-fixed file")
        bf = BestFixed.load(args.best_fixed)
    kwargs = json_dict(args.env_kwargs, "--env-kwargs") if args.env_kwargs is not None else None
    if kwargs is None:
        kwargs = tuner.run_kwargs() if tuner else {}
    check_env_config(args.env, kwargs)
    doc = headroom(
        args.env,
        EVAL_SEEDS[: args.seeds],
        tuner=tuner,
        best_fixed=bf,
        trials=args.trials,
        env_kwargs=kwargs,
        sampler_seed=args.seed,
    )
    doc["command"] = "jerkadm headroom " + " ".join(argv if argv is not None else __import__("sys").argv[2:])
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "headroom.json"), "w") as fh:
        json.dump(doc, fh, indent=1)
    table = headroom_table(doc)
    with open(os.path.join(args.out, "headroom.md"), "w") as fh:
        fh.write(table)
    print(table, end="")
    print(f"wrote {args.out}/headroom.json, headroom.md ({doc['seconds']:.0f} s)")
    return 0
