"""Resumable training: a killed or interrupted run continues from its last checkpoint."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from agents.training import train as train_mod
from agents.training.train import latest_checkpoint, load_config, train

#: PPO with rollouts of 2 envs x 64 steps = 128 env steps, on 1 s episodes.
ROLLOUT = 128
PPO_CONFIG = {
    "algo": "ppo",
    "env_id": "jerkadm/PoleContact-v0",
    # 0.5 s env steps: heavy enough that the run's second half outlasts the kill test's sleep
    # (with 0.1 s steps the native vector env finished it first on a quiet machine)
    "env_kwargs": {"episode_seconds": 1.0, "ticks_per_step": 250},
    "n_envs": 2,
    "total_timesteps": 600,  # PPO rounds up to 5 whole rollouts: 640
    "seed": 0,
    "policy_kwargs": {"net_arch": [16]},
    "algo_kwargs": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    "eval_freq": 256,
    "n_eval_episodes": 1,
    "checkpoint_freq": ROLLOUT,
    "progress_bar": False,
}
RUN_TIMEOUT = 180


def _config(tmp_path, **changes) -> str:
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump({**PPO_CONFIG, **changes}))
    return str(path)


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "agents.cli", "train", *args]


def _info(run_dir) -> dict:
    return yaml.safe_load(open(os.path.join(run_dir, "train_info.yaml")))


def _tb_steps(run_dir) -> tuple[list[str], list[int]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tb = os.path.join(run_dir, "tensorboard")
    runs = sorted(os.listdir(tb))
    acc = EventAccumulator(os.path.join(tb, runs[-1]))
    acc.Reload()
    return runs, [e.step for e in acc.Scalars("time/fps")]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("whole")
    return train(load_config(_config(tmp), runs_dir=str(tmp / "runs"), name="whole"), verbose=0)


def _wait_for(predicate, timeout: float = RUN_TIMEOUT, what: str = "condition"):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _checkpointed(run_dir: str, steps: int):
    def check() -> bool:
        ckpt = latest_checkpoint(run_dir)
        return ckpt is not None and json.load(open(os.path.join(ckpt, "state.json")))["num_timesteps"] >= steps

    return check


def test_a_killed_run_resumes_and_ends_where_an_uninterrupted_one_does(tmp_path, uninterrupted):
    run_dir = str(tmp_path / "runs" / "killed")
    proc = subprocess.Popen(
        _cli("--config", _config(tmp_path), "--name", "killed", "--runs-dir", str(tmp_path / "runs")),
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    _wait_for(_checkpointed(run_dir, PPO_CONFIG["total_timesteps"] // 2), what="a checkpoint at half the budget")
    time.sleep(float(np.random.default_rng(0).uniform(0.2, 0.8)))  # somewhere after it, not right at it
    _, reached = _tb_steps(run_dir)  # what the run had done when it was killed
    os.killpg(proc.pid, signal.SIGKILL)
    assert not os.path.exists(os.path.join(run_dir, "train_info.yaml")), "the run finished before the kill"
    proc.wait(timeout=30)
    again = subprocess.run(_cli("--resume", run_dir), cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert again.returncode == 0, again.stderr[-3000:]
    info, whole = _info(run_dir), _info(uninterrupted)
    assert info["num_timesteps"] == whole["num_timesteps"] == 640  # whole rollouts
    assert info["resumes"] == 1 and info["resumed_from"] >= max(reached) - PPO_CONFIG["checkpoint_freq"]
    # the evaluation history and the TensorBoard run go on where they were
    evals = np.load(os.path.join(run_dir, "evaluations.npz"))["timesteps"].tolist()
    assert evals == np.load(os.path.join(uninterrupted, "evaluations.npz"))["timesteps"].tolist()
    runs, steps = _tb_steps(run_dir)
    assert (
        runs == ["PPO_1"]
        and max(steps) == 640
        and min(s for s in steps if s > info["resumed_from"]) == info["resumed_from"] + ROLLOUT
    )


def test_ctrl_c_writes_a_checkpoint_that_resumes(tmp_path, uninterrupted):
    run_dir = str(tmp_path / "runs" / "ctrl_c")
    log = tmp_path / "train.log"
    with open(log, "w") as fh:  # no periodic checkpoints: only Ctrl-C writes one
        proc = subprocess.Popen(
            _cli(
                "--config",
                _config(tmp_path, checkpoint_freq=0),
                "--name",
                "ctrl_c",
                "--runs-dir",
                str(tmp_path / "runs"),
            ),
            cwd=tmp_path,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        # PPO prints a rollout's table (with its "iterations") before it trains on it: 3 tables, 2 rollouts
        # trained on. The evaluations print tables too, without "iterations": they must not count.
        _wait_for(lambda: log.read_text().count("iterations") >= 3, what="three rollouts")
        os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the trainer and its env workers
        assert proc.wait(timeout=60) == train_mod.INTERRUPTED_EXIT, log.read_text()[-3000:]
    ckpt = latest_checkpoint(run_dir)
    assert ckpt is not None and "resume with: jerkadm train --resume" in log.read_text()
    with open(os.path.join(ckpt, "state.json")) as fh:
        steps = json.load(fh)["num_timesteps"]
    assert steps >= 2 * ROLLOUT and steps % ROLLOUT == 0  # the unfinished rollout is dropped
    again = subprocess.run(_cli("--resume", run_dir), cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert again.returncode == 0, again.stderr[-3000:]
    assert _info(run_dir)["num_timesteps"] == _info(uninterrupted)["num_timesteps"]


def test_sac_resumes_with_its_replay_buffer_and_a_failed_write_keeps_the_last_checkpoint(tmp_path, monkeypatch):
    from stable_baselines3 import SAC

    cfg = dict(
        algo="sac",
        env_id="jerkadm/PoleContact-v0",
        env_kwargs={"episode_seconds": 1.0},
        n_envs=1,
        total_timesteps=150,
        policy_kwargs={"net_arch": [16]},
        algo_kwargs={"learning_starts": 50, "batch_size": 32, "buffer_size": 1000},
        eval_freq=0,
        checkpoint_freq=50,
        progress_bar=False,
    )
    run_dir = train(load_config(None, **cfg, runs_dir=str(tmp_path), name="sac"), verbose=0)
    first = latest_checkpoint(run_dir)
    resumed = train(
        load_config(None, **{**cfg, "total_timesteps": 250}, runs_dir=str(tmp_path), name="sac"), verbose=0, resume=True
    )
    ckpt = latest_checkpoint(resumed)
    assert _info(resumed)["resumed_from"] == 150 and _info(resumed)["num_timesteps"] == 250
    model = SAC.load(os.path.join(ckpt, "model.zip"))
    model.load_replay_buffer(os.path.join(ckpt, "replay_buffer.pkl"))
    assert model.num_timesteps == 250 and model.replay_buffer.size() == 250  # the first 150 transitions came along

    # a write that dies half way (after the model, before the rest) leaves the latest checkpoint as it was
    def die(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(json, "dump", die)
    with pytest.raises(OSError, match="disk full"):
        train_mod.write_checkpoint(resumed, model, {"num_timesteps": 999})
    monkeypatch.undo()
    assert latest_checkpoint(resumed) == ckpt and first != ckpt
    assert sorted(d for d in os.listdir(os.path.dirname(ckpt)) if d.startswith(".tmp")) == []
    assert SAC.load(os.path.join(ckpt, "model.zip")).num_timesteps == 250


def test_resume_needs_a_checkpoint(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        train(load_config(_config(tmp_path), runs_dir=str(tmp_path), name="none"), resume=True)
