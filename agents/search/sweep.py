"""Training seeds as trials of one Optuna study, so that several machines share them.

    jerkadm sweep --config configs/ppo_pole.yaml --seeds 0-9 --storage postgresql://user@host:5432/db

Each seed is an enqueued trial (parameter ``seed``). Every machine running the same command
takes the next seed nobody holds, trains it into ``<runs-dir>/<study>_seed<N>/`` and tells the
study the run's mean return on the validation episodes (``VALIDATION_SEEDS``, the first
``n_eval_episodes`` of them). A worker records a heartbeat for its seed; the seed of a worker
that dies is failed once its heartbeat is ``grace_period`` s old and handed to the next free
worker, which starts it over, unless the run's checkpoints lie on a filesystem all machines
share: then it resumes from the last one (``jerkadm train --resume``). Ctrl-C checkpoints the
run (see :mod:`agents.training.train`) and gives its seed back to the study.
"""

from __future__ import annotations

import os
import time
from typing import Any, cast

from .storage import (
    GRACE_PERIOD,
    HEARTBEAT_INTERVAL,
    STORAGE_POLL_SECONDS,
    TrialBook,
    open_storage,
    quiet_optuna,
    shown_url,
    worker_id,
)

__all__ = ["parse_seeds", "sweep", "main"]


def parse_seeds(text: str) -> list[int]:
    """``"0-9"``, ``"0,3,5"`` or ``"0-4,8"`` -> sorted distinct seeds.

    Raises:
        ValueError: on anything else, or an empty range.
    """
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        try:
            a, b = (int(lo), int(hi)) if sep else (int(part), int(part))
        except ValueError:
            raise ValueError(f"seeds must look like 0-9 or 0,3,5 (got {text!r})") from None
        if b < a or a < 0:
            raise ValueError(f"bad seed range {part!r} in {text!r}")
        seeds.update(range(a, b + 1))
    return sorted(seeds)


def validation_return(run_dir: str, env_id: str, env_kwargs: dict, episodes: int) -> float:
    """Mean return of the run's final model on the first ``episodes`` validation seeds."""
    import numpy as np

    from jerkadm_env.envs import VALIDATION_SEEDS

    from ..evaluation.evaluate import load_run, run_episode

    policy = load_run(run_dir)
    return float(
        np.mean(
            [
                run_episode(policy, env_id, s, env_kwargs=env_kwargs).values["return"]
                for s in VALIDATION_SEEDS[:episodes]
            ]
        )
    )


def _seed_of(trial) -> int | None:
    """A trial's seed: its parameter, or for an enqueued trial not yet taken up its fixed one."""
    return trial.params.get("seed", trial.system_attrs.get("fixed_params", {}).get("seed"))


def _first_of_seed(book: TrialBook, seed: int) -> int:
    """The lowest-numbered live (WAITING, RUNNING, COMPLETE) trial of ``seed``: the one that trains it.

    Every worker applies the same rule, so when two machines enqueued one seed twice, exactly
    one of its trials is trained and the others are dropped, whoever claims them.
    """
    from optuna.trial import TrialState

    live = book.trials((TrialState.WAITING, TrialState.RUNNING, TrialState.COMPLETE))
    return min(t.number for t in live if _seed_of(t) == seed)


def sweep(
    config: str,
    seeds: list[int],
    storage: str,
    *,
    study_name: str | None = None,
    runs_dir: str | None = None,
    heartbeat_interval: int = HEARTBEAT_INTERVAL,
    grace_period: int = GRACE_PERIOD,
    verbose: bool = True,
) -> dict[str, Any]:
    """Train ``config`` once per seed, the seeds shared through ``storage`` by every worker.

    Returns when no seed is left to take and none is held by another worker.

    Returns:
        dict: ``seeds`` {seed: validation return} of the COMPLETE trials, ``trained`` (the seeds
        this worker trained), ``study_name``, ``storage``.
    """
    import optuna
    from optuna.distributions import IntDistribution
    from optuna.trial import TrialState

    from ..training.train import latest_checkpoint, load_config, train

    if not seeds:
        raise ValueError("no seeds to train")
    base = load_config(config)  # fails early on a bad config
    runs_dir = runs_dir or base.runs_dir
    study_name = study_name or f"sweep_{os.path.splitext(os.path.basename(config))[0]}"
    quiet_optuna()
    study = optuna.create_study(
        study_name=study_name,
        storage=open_storage(storage, heartbeat_interval, grace_period),
        direction="maximize",
        load_if_exists=True,
    )
    book = TrialBook(study, worker_id(), {}, grace_period=grace_period)
    have = {_seed_of(t) for t in book.trials()}
    for s in seeds:
        if s not in have:  # machines starting together may still both enqueue a seed: see _is_duplicate
            study.enqueue_trial({"seed": s}, skip_if_exists=True)
    space = IntDistribution(min(seeds), max(seeds))
    trained = []
    try:
        while True:
            book.fail_abandoned()
            trial = book.claim_waiting()
            if trial is None:
                waiting, running = book.pending()
                if waiting == running == 0:
                    break
                time.sleep(
                    STORAGE_POLL_SECONDS
                )  # seeds others hold: they finish, or come back when their worker is gone
                continue
            seed = trial.suggest_int("seed", space.low, space.high)
            first = _first_of_seed(book, seed)
            if first != trial.number:
                book.drop(trial, f"duplicate of trial {first} (seed {seed})")
                continue
            name = f"{study_name}_seed{seed}"
            run_dir = os.path.join(runs_dir, name)
            again = latest_checkpoint(run_dir) is not None
            if verbose:
                print(
                    f"sweep: seed {seed} ({'resuming ' + run_dir if again else 'training into ' + run_dir})", flush=True
                )
            cfg = load_config(config, seed=seed, name=name, runs_dir=runs_dir, progress_bar=False)
            train(cfg, verbose=0, resume=again)
            trial.set_user_attr("run_dir", os.path.abspath(run_dir))
            value = validation_return(run_dir, cfg.env_id, cfg.env_kwargs, cfg.n_eval_episodes)
            book.tell(trial, value, env_steps=cfg.total_timesteps)
            trained.append(seed)
    except BaseException as exc:
        book.fail_held("interrupted" if isinstance(exc, KeyboardInterrupt) else f"{exc.__class__.__name__}: {exc}")
        raise
    finally:
        book.close()
    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    return {
        "seeds": {int(t.params["seed"]): float(cast(float, t.value)) for t in done},  # COMPLETE trials have values
        "trained": trained,
        "study_name": study_name,
        "storage": shown_url(storage),
    }


def main(argv: list[str] | None = None) -> int:
    """``jerkadm sweep``: train one config for many seeds, shared through an Optuna storage; returns 0.

    Without ``--storage`` the storage is an SQLite file in the runs directory; the result is printed as JSON.
    """
    import argparse
    import json

    p = argparse.ArgumentParser(
        prog="jerkadm sweep", description="Train one config for many seeds, shared through an Optuna storage."
    )
    p.add_argument("--config", required=True, help="YAML training config (see agents/train.py)")
    p.add_argument("--seeds", required=True, help="seeds to train: 0-9, 0,3,5 or 0-4,8")
    p.add_argument(
        "--storage",
        default=None,
        help="Optuna RDB URL shared by the machines (postgresql://..., "
        "with the [distributed] extra); default: an SQLite file in the runs directory",
    )
    p.add_argument("--study-name", default=None, help="default: sweep_<config name>")
    p.add_argument(
        "--runs-dir",
        default=None,
        help="where the runs go (default: the config's runs_dir); "
        "on a filesystem all machines share, a retried seed resumes instead of starting over",
    )
    p.add_argument("--heartbeat-interval", type=int, default=HEARTBEAT_INTERVAL)
    p.add_argument("--grace-period", type=int, default=GRACE_PERIOD)
    args = p.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        p.error(str(exc))
    storage = args.storage
    if storage is None:
        from ..training.train import load_config

        runs_dir = args.runs_dir or load_config(args.config).runs_dir
        os.makedirs(runs_dir, exist_ok=True)
        storage = f"sqlite:///{os.path.abspath(os.path.join(runs_dir, 'sweep.db'))}"
    res = sweep(
        args.config,
        seeds,
        storage,
        study_name=args.study_name,
        runs_dir=args.runs_dir,
        heartbeat_interval=args.heartbeat_interval,
        grace_period=args.grace_period,
    )
    print(json.dumps(res, indent=2))
    return 0
