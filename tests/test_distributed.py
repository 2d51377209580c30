"""The BestFixed search on a real PostgreSQL server: batched workers, killed workers, a restarted
server, Ctrl-C; and the batched play it rests on."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from agents.evaluation.policies import Table1, episode_return
from agents.search import best_fixed as baselines
from agents.search.best_fixed import make_batch_env, open_storage, play_batch, tune_fixed
from jerkadm_env.envs import EVAL_SEEDS, TRAIN_SEED_LIMIT

ENV = "jerkadm/PoleContact-v0"
#: 1 s episodes (10 env steps): the search's logic, not its result, is under test.
SHORT = {"episode_seconds": 1.0}
STEPS_PER_EPISODE = 10
#: Seconds a search subprocess may take before the test gives up on it.
RUN_TIMEOUT = 180


# ------------------------------------------------------------------ batched play
class Countdown(gym.Env):
    """Episode length 1 + seed % 4 steps; reward = action[0] per step (to check the masking)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.left = 1 + (int(seed) if seed is not None else int(self.np_random.integers(4))) % 4
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.left -= 1
        return np.zeros(1, np.float32), float(action[0]), self.left == 0, False, {}


gym.register("test/Countdown-v0", entry_point=Countdown)


def test_batched_play_counts_each_episode_once_whatever_its_length():
    venv = make_batch_env("test/Countdown-v0", 4, {})
    actions = np.array([[0.5], [-1.0], [0.25]], np.float32)  # 3 trials, one idle sub-env
    seeds = np.array([[0, 3, 6], [1, 1, 2], [3, 0, 5]])
    returns, steps = play_batch(venv, actions, seeds)
    lengths = 1 + seeds % 4
    np.testing.assert_allclose(returns, actions[:, :1] * lengths)
    np.testing.assert_array_equal(steps, lengths.sum(axis=1))
    with pytest.raises(ValueError, match="do not fit"):
        play_batch(venv, np.zeros((5, 1)), np.zeros((5, 1), int))


def test_batched_play_equals_single_env_episodes():
    venv = make_batch_env(ENV, 2, SHORT)
    actions = np.stack([Table1().action, np.full(5, 0.8, np.float32)])
    seeds = np.array([[11, 12], [13, 14]])
    returns, steps = play_batch(venv, actions, seeds)
    env = gym.make(ENV, **SHORT)
    for i in range(2):
        single = [episode_return(env, actions[i], int(s)) for s in seeds[i]]
        np.testing.assert_allclose(returns[i], [r for r, _ in single], rtol=1e-9)
        assert steps[i] == sum(n for _, n in single)


def test_search_is_reproducible_with_one_worker_and_never_plays_evaluation_seeds(tmp_path, monkeypatch):
    seen: list[int] = []
    real = baselines.make_batch_env

    class Recorder(gym.vector.VectorWrapper):
        def reset(self, *, seed=None, options=None):
            seen.extend(seed)
            return self.env.reset(seed=seed, options=options)

    monkeypatch.setattr(baselines, "make_batch_env", lambda *a: Recorder(real(*a)))
    runs = []
    for k in range(2):
        storage = f"sqlite:///{tmp_path / f'r{k}.db'}"
        res = tune_fixed(
            ENV, 150, env_kwargs=SHORT, seed=5, batch=3, episodes_per_trial=2, storage=storage, verbose=False
        )
        trials = optuna.load_study(study_name=res["study_name"], storage=storage).trials
        runs.append([(t.params, t.value) for t in trials])
    assert runs[0] == runs[1] and len(runs[0]) >= 6
    np.testing.assert_allclose(list(runs[0][0][0].values()), Table1().action, atol=1e-6)  # Table 1 first
    assert seen and max(seen) < TRAIN_SEED_LIMIT and not set(seen) & set(EVAL_SEEDS)


def test_postgresql_url_without_its_driver_names_the_extra():
    with pytest.raises(ImportError, match=r"\[distributed\]"):
        open_storage("postgresql+psycopg2://postgres@127.0.0.1:1/none")
    assert baselines.shown_url("postgresql://lab:secret@db:5432/x") == "postgresql://lab:***@db:5432/x"


# ------------------------------------------------------------------ two workers, one study
def _study(url: str, name: str):
    return optuna.load_study(study_name=name, storage=url)


def test_two_workers_share_one_postgresql_study(pg_server, capfd):
    name, budget, batch, episodes = "two_workers", 240, 3, 2
    study = optuna.create_study(study_name=name, storage=pg_server.url, direction="maximize")
    rng = np.random.default_rng(0)
    enqueued = [{f"a{i}": float(v) for i, v in enumerate(rng.uniform(-1, 1, 5))} for _ in range(6)]
    for params in enqueued:
        study.enqueue_trial(params)
    res = tune_fixed(
        ENV,
        budget,
        env_kwargs=SHORT,
        seed=1,
        storage=pg_server.url,
        study_name=name,
        n_workers=2,
        batch=batch,
        episodes_per_trial=episodes,
        heartbeat_interval=1,
        grace_period=5,
        verbose=False,
    )
    err = capfd.readouterr().err
    trials = _study(pg_server.url, name).trials  # a fresh reader
    assert all(t.state == TrialState.COMPLETE for t in trials)
    assert len({t.user_attrs["worker"] for t in trials}) == 2  # both workers played
    # within the budget, plus at most one batch per worker
    assert budget <= res["env_steps"] <= budget + 2 * batch * episodes * STEPS_PER_EPISODE
    # every enqueued trial was played exactly once, by one worker
    for params in enqueued:
        assert sum(t.params == params for t in trials) == 1
    assert "handed to another worker" not in err
    best = max((t for t in trials if t.state == TrialState.COMPLETE), key=lambda t: t.value)
    assert res["train_return"] == best.value and res["best_trial"] == best.number


# ------------------------------------------------------------------ faults, as subprocesses
def _tune_cmd(url: str, name: str, out, budget: int, workers: int = 2, episode_seconds: float = 2.0) -> list[str]:
    return [
        sys.executable,
        "-m",
        "agents.cli",
        "tune-fixed",
        "--storage",
        url,
        "--study-name",
        name,
        "--budget",
        str(budget),
        "--workers",
        str(workers),
        "--batch",
        "2",
        "--episodes-per-trial",
        "2",
        "--env-kwargs",
        json.dumps({"episode_seconds": episode_seconds}),
        "--heartbeat-interval",
        "1",
        "--grace-period",
        "3",
        "--seed",
        "4",
        "--out",
        str(out),
    ]


def _wait_for(predicate, timeout: float = 60.0, what: str = "condition"):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _trials(url: str, name: str, *states):
    try:
        return _study(url, name).get_trials(states=states or None)
    except KeyError:  # not created yet
        return []


def _assert_finished(url: str, name: str, budget: int) -> list:
    trials = _study(url, name).trials
    states = {t.state for t in trials}
    assert TrialState.RUNNING not in states and TrialState.WAITING not in states, states
    assert sum(t.user_attrs.get("env_steps", 0) for t in trials) >= budget
    return trials


def test_a_killed_worker_s_trials_are_failed_by_heartbeat_and_retried(pg_server, tmp_path):
    name, budget = "killed", 480
    proc = subprocess.Popen(
        _tune_cmd(pg_server.url, name, tmp_path / "bf.json", budget),
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    running = _wait_for(lambda: _trials(pg_server.url, name, TrialState.RUNNING), what="a RUNNING trial")
    victim = running[0].user_attrs.get("worker") or _wait_for(
        lambda: _trials(pg_server.url, name, TrialState.RUNNING)[0].user_attrs.get("worker"), what="its worker"
    )
    pid = int(victim.rsplit(":", 1)[1])
    assert pid != proc.pid  # a spawned worker, not the command itself
    os.kill(pid, signal.SIGKILL)
    t_kill = time.monotonic()
    out, err = proc.communicate(timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, err
    trials = _assert_finished(pg_server.url, name, budget)
    failed = [t for t in trials if t.state == TrialState.FAIL]
    # the victim's: taken up (worker recorded), or asked for just before the kill and never taken up
    assert any(t.user_attrs.get("worker") == victim for t in failed)
    assert all(t.user_attrs.get("worker", victim) == victim for t in failed)
    for t in failed:  # each killed trial was played again
        retries = [r for r in trials if t.number in r.system_attrs.get("retry_history", [])]
        assert any(r.state == TrialState.COMPLETE for r in retries), t.number
        if (
            t.user_attrs.get("taken_up") == t.number
        ):  # its parameters were drawn: the retry plays them, on the same episodes
            assert all(
                r.params == t.params and r.user_attrs["episodes_of"] == t.user_attrs["episodes_of"] for r in retries
            )
    assert json.loads((tmp_path / "bf.json").read_text())["env_steps"] >= budget
    assert time.monotonic() - t_kill < RUN_TIMEOUT


def test_a_rerun_cleans_up_after_a_search_killed_whole(pg_server, tmp_path):
    name, budget = "killed_whole", 240
    cmd = _tune_cmd(pg_server.url, name, tmp_path / "bf.json", budget, workers=1)
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(
        lambda: [t for t in _trials(pg_server.url, name, TrialState.RUNNING) if "worker" in t.user_attrs],
        what="a RUNNING trial",
    )
    proc.kill()  # the only worker: its trials stay RUNNING, with no heartbeat any more
    proc.wait(timeout=30)
    orphans = {t.number for t in _trials(pg_server.url, name, TrialState.RUNNING)}
    assert orphans
    again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert again.returncode == 0, again.stderr
    trials = _assert_finished(pg_server.url, name, budget)
    for n in orphans:
        assert trials[n].state == TrialState.FAIL
        assert any(r.state == TrialState.COMPLETE and n in r.system_attrs.get("retry_history", []) for r in trials)


def test_search_survives_a_server_restart_and_a_rerun_loses_nothing(pg_server, tmp_path):
    name, budget = "restart", 480
    cmd = _tune_cmd(pg_server.url, name, tmp_path / "bf.json", budget)
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len(_trials(pg_server.url, name, TrialState.COMPLETE)) >= 3, what="3 complete trials")
    pg_server.restart()  # every connection is cut
    out, err = proc.communicate(timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, err
    before = _assert_finished(pg_server.url, name, budget)
    again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert again.returncode == 0, again.stderr
    after = _assert_finished(pg_server.url, name, budget)
    assert [(t.number, t.state, t.params, t.value) for t in after] == [
        (t.number, t.state, t.params, t.value) for t in before
    ]


def test_ctrl_c_leaves_no_running_trial_and_a_rerun_plays_the_interrupted_ones(pg_server, tmp_path):
    name, budget = "ctrl_c", 480
    cmd = _tune_cmd(pg_server.url, name, tmp_path / "bf.json", budget)
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    _wait_for(lambda: len(_trials(pg_server.url, name, TrialState.RUNNING)) >= 2, what="2 RUNNING trials")
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the command and its workers
    out, err = proc.communicate(timeout=RUN_TIMEOUT)
    assert proc.returncode != 0
    trials = _trials(pg_server.url, name)
    assert not [t.number for t in trials if t.state == TrialState.RUNNING]
    interrupted = [t for t in trials if t.state == TrialState.FAIL]
    assert interrupted and all(t.user_attrs["fail_reason"] == "interrupted" for t in interrupted)
    again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert again.returncode == 0, again.stderr
    trials = _assert_finished(pg_server.url, name, budget)
    for t in interrupted:
        assert any(
            r.state == TrialState.COMPLETE and t.number in r.system_attrs.get("retry_history", []) for r in trials
        )


# ------------------------------------------------------------------ training seeds and rl-zoo3 on the server
def test_parse_seeds():
    from agents.search.sweep import parse_seeds

    assert parse_seeds("0-3") == [0, 1, 2, 3] and parse_seeds("5,1-2,5") == [1, 2, 5]
    for bad in ("3-1", "a", "1-", ""):
        with pytest.raises(ValueError):
            parse_seeds(bad)


def test_two_machines_share_the_training_seeds_of_one_sweep(pg_server, tmp_path):
    import yaml

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "algo": "ppo",
                "env_kwargs": SHORT,
                "n_envs": 1,
                "total_timesteps": 64,
                "policy_kwargs": {"net_arch": [8]},
                "algo_kwargs": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
                "eval_freq": 0,
                "n_eval_episodes": 1,
                "checkpoint_freq": 0,
                "progress_bar": False,
            }
        )
    )
    cmd = [
        sys.executable,
        "-m",
        "agents.cli",
        "sweep",
        "--config",
        str(cfg),
        "--seeds",
        "0-3",
        "--storage",
        pg_server.url,
        "--study-name",
        "seeds",
        "--runs-dir",
        str(tmp_path / "runs"),
    ]
    study = optuna.create_study(study_name="seeds", storage=pg_server.url, direction="maximize")
    for _ in range(2):  # what two machines that start at the same moment can do
        study.add_trial(optuna.trial.create_trial(state=TrialState.WAITING, system_attrs={"fixed_params": {"seed": 1}}))
    procs = [
        subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)
    ]
    outs = [p.communicate(timeout=RUN_TIMEOUT) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [e[-2000:] for _, e in outs]
    trials = _study(pg_server.url, "seeds").trials
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    assert sorted(t.params["seed"] for t in done) == [0, 1, 2, 3] and all(
        np.isfinite(t.value) for t in done
    )  # each seed once
    # a seed both machines enqueued at once is trained once; its other trial is dropped, not retried
    dropped = [t for t in trials if t not in done]
    assert dropped and all(
        t.state == TrialState.FAIL and t.user_attrs["fail_reason"].startswith("duplicate") for t in dropped
    )
    trained = [json.loads(out[out.index("{") :])["trained"] for out, _ in outs]
    assert sorted(trained[0] + trained[1]) == [0, 1, 2, 3]
    for s in range(4):
        assert (tmp_path / "runs" / f"seeds_seed{s}" / "model.zip").exists()


def test_rl_zoo3_optimizes_hyperparameters_on_the_server(pg_server, tmp_path):
    conf = os.path.join(os.path.dirname(__file__), "..", "configs", "rl_zoo3_ppo.yml")
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        ENV,
        "--gym-packages",
        "jerkadm_env",
        "-conf",
        conf,
        "-optimize",
        "--storage",
        pg_server.url,
        "--study-name",
        "zoo",
        "--n-trials",
        "1",
        "--sampler",
        "random",
        "--pruner",
        "none",
        "-n",
        "64",
        "--n-evaluations",
        "1",
        "--eval-episodes",
        "1",
        "--env-kwargs",
        "episode_seconds:1.0",
        "ticks_per_step:2",
        "-params",
        "n_envs:1",
        "--no-optim-plots",
        "--log-folder",
        str(tmp_path / "logs"),
    ]  # 2 ticks per env step: a trial in seconds
    # with seed 2 rl-zoo3's random sampler draws PPO's smallest settings (32 steps, 1 epoch): seconds, not a
    # minute; and one OpenMP thread for torch: rl-zoo3 does not set it, and on a loaded 2-core machine
    # torch's spinning worker threads made each forward pass of the tiny MLP take milliseconds
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    run = subprocess.run(
        [*cmd, "--seed", "2"], cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT, env=env
    )
    assert run.returncode == 0, run.stderr[-3000:]
    trials = _study(pg_server.url, "zoo").trials  # what another machine reading the study sees
    assert len(trials) == 1 and trials[0].state == TrialState.COMPLETE and "n_steps_pow" in trials[0].params
