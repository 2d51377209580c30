"""Constrained training (agents.training.constraint): the reward's weights move to keep a mean cost at a limit."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
import pytest
import yaml

import jerkadm_env  # noqa: F401  (registers the envs)
from agents.evaluation.evaluate import run_episode
from agents.evaluation.policies import FixedPolicy
from agents.training.constraint import CONSTRAINT_LOG, check_constraint, deterministic_costs
from agents.training.train import load_config, resume, train

ENV = "jerkadm/PoleContact-v0"
#: PPO rollouts of 2 robots x 32 steps of 0.1 s (each rollout reaches the pole).
CONFIG = {
    "env_id": ENV,
    "env_kwargs": {"preference": 0.5},
    "n_envs": 2,
    "total_timesteps": 192,  # 3 rollouts
    "seed": 0,
    "policy_kwargs": {"net_arch": [16]},
    "algo_kwargs": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "eval_freq": 0,
    "progress_bar": False,
}


def test_the_env_rewards_with_the_weights_it_is_given():
    """After set_reward_weights(a, b), each step's reward is a * its vibration term + b * its responsiveness term."""
    env = gym.make(ENV, preference=0.5).unwrapped
    env.reset(seed=3)
    env.set_reward_weights(vibration=0.2, responsiveness=3.0)
    rng = np.random.default_rng(0)
    terms = []
    term = trunc = False
    while not (term or trunc):
        _, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 5))
        assert reward == pytest.approx(0.2 * info["reward_vibration"] + 3.0 * info["reward_responsiveness"], abs=1e-12)
        terms.append((info["reward_vibration"], info["reward_responsiveness"]))
    assert np.all(np.min(terms, axis=0) < 0)  # both terms are there (responsiveness in contact), so both count
    assert env.episode_preference == 0.5  # the observation's w stays
    for bad in (-1.0, float("nan"), float("inf"), True):
        with pytest.raises(ValueError, match="finite number >= 0"):
            env.set_reward_weights(vibration=bad, responsiveness=1.0)
    with pytest.raises(ValueError, match="draws its weights"):
        gym.make(ENV, preference="random").unwrapped.set_reward_weights(vibration=1.0, responsiveness=0.0)


@pytest.mark.parametrize(
    "constraint, kwargs, match",
    [
        ({"cost": "stops", "limit": 0.1}, {"preference": 0.5}, "cost must be one of"),
        ({"cost": "vibration", "limit": 0.0}, {"preference": 0.5}, "limit must be a finite number"),
        ({"cost": "vibration", "limit": float("nan")}, {"preference": 0.5}, "limit must be a finite number"),
        (
            {"cost": "vibration", "limit": float("inf")},
            {"preference": 0.5},
            r"limit must be a finite number in \(0, inf\)",
        ),
        ({"cost": "vibration", "limit": 0.5, "rate": 2.0}, {"preference": 0.5}, "rate must be a finite number"),
        ({"cost": "vibration", "limit": 0.5, "lr": 0.1}, {"preference": 0.5}, "unknown keys"),
        ({"cost": "vibration", "limit": 0.5, "measure": "median"}, {"preference": 0.5}, "measure must be one of"),
        ({"cost": "vibration", "limit": 0.5, "every": 0}, {"preference": 0.5}, "every must be an integer"),
        ({"cost": "vibration", "limit": 0.5, "episodes": 1000}, {"preference": 0.5}, "episodes must be an integer"),
        ({"cost": "vibration", "limit": 0.5}, {}, "one trade-off w"),
        ({"cost": "vibration", "limit": 0.5}, {"preference": "random"}, "one trade-off w"),
        ([0.5], {"preference": 0.5}, "must be a mapping"),
        ({"cost": "vibration"}, {"preference": 0.5}, "either limit or reference"),
        ({"cost": "vibration", "limit": 0.5, "reference": "bf.json"}, {"preference": 0.5}, "either limit or reference"),
        ({"cost": "vibration", "limit": 0.5, "ratio": 0.9}, {"preference": 0.5}, "ratio goes with reference"),
        ({"cost": "vibration", "limit": 0.5, "ratio": 20}, {"preference": 0.5}, "ratio goes with reference"),
        (
            {"cost": "vibration", "reference": "bf.json", "ratio": -1},
            {"preference": 0.5},
            "ratio must be a finite number",
        ),
        (
            {"cost": "vibration", "limit": 0.5, "measure": "rollouts", "every": 2},
            {"preference": 0.5},
            "every and episodes go with measure: deterministic",
        ),
        (
            {"cost": "vibration", "reference": "bf.json", "measure": "rollouts"},
            {"preference": 0.5},
            "measured deterministically",
        ),
    ],
)
def test_a_bad_constraint_is_refused_with_the_config(constraint, kwargs, match):
    with pytest.raises(ValueError, match=match):
        check_constraint(constraint, kwargs)
    with pytest.raises(ValueError, match=match):
        load_config(None, env_kwargs=kwargs, constraint=constraint)


def test_a_constraint_is_refused_for_an_algorithm_other_than_ppo():
    """PPO's rollouts schedule the measurements; SAC's one-step "rollouts" would measure at every step."""
    with pytest.raises(ValueError, match="PPO only.*'sac'"):
        load_config(None, algo="sac", env_kwargs={"preference": 0.5}, constraint={"cost": "vibration", "limit": 0.5})


def test_the_deterministic_measurement_is_what_evaluate_measures():
    """deterministic_costs plays the episodes side by side; each one's mean costs are those of
    jerkadm evaluate's episode from the same seed, and it returns their average."""
    policy = FixedPolicy(np.array([0.3, -0.5, 0.1, 0.8, -0.2]))
    seeds = [11, 12, 13]
    kwargs = {"preference": 0.5}
    got = deterministic_costs(policy.predict, ENV, kwargs, seeds)
    episodes = [run_episode(policy, ENV, s, env_kwargs=kwargs).values for s in seeds]
    for cost in ("vibration", "responsiveness"):
        assert got[cost] == pytest.approx(np.mean([e[cost] for e in episodes]), rel=1e-12, abs=1e-15)
    assert got["responsiveness"] > 0 and got["vibration"] > 0


@pytest.mark.parametrize(
    "measure, cost, limit, direction",
    [
        ("rollouts", "responsiveness", 1e-6, +1),
        ("rollouts", "vibration", 1e6, -1),
        ("deterministic", "responsiveness", 1e-6, +1),
    ],
)
def test_training_moves_the_weight_until_the_cost_keeps_its_limit(tmp_path, measure, cost, limit, direction):
    """A limit no measurement keeps raises the constrained cost's weight at every measurement; one
    every measurement keeps lowers it; the log has each measurement's mean costs and the weights around it."""
    counts = {"every": 1, "episodes": 2} if measure == "deterministic" else {}
    constraint = {"cost": cost, "limit": limit, "measure": measure, **counts}
    cfg = load_config(None, **CONFIG, runs_dir=str(tmp_path), name="c", constraint=constraint)
    run = train(cfg, verbose=0)
    with open(os.path.join(run, CONSTRAINT_LOG)) as fh:
        log = json.load(fh)
    measured = log["measurements"]
    assert [r["num_timesteps"] for r in measured] == [64, 128, 192]
    assert measured[0]["weight_before"] == 0.5  # w = 0.5: each cost starts at half
    weights = [r["weight_before"] for r in measured] + [measured[-1]["weight_after"]]
    steps = np.diff(weights)
    np.testing.assert_allclose(steps, direction * 0.02, atol=1e-6)  # a violation counts at most 1: steps of rate
    assert all(r["responsiveness"] > 0 and r["vibration"] > 0 for r in measured)
    with open(os.path.join(run, "config.yaml")) as fh:
        assert yaml.safe_load(fh)["constraint"] == {**constraint, "rate": 0.02}


def test_a_reference_sets_the_limit_from_its_own_cost_on_the_same_episodes(tmp_path):
    """reference + ratio: the limit is ratio x the BestFixed's cost on the measurement's episodes, measured
    as jerkadm evaluate measures it; a limit below what the tuner keeps raises the cost's weight."""
    action = [0.3, -0.5, 0.1, 0.8, -0.2]
    ref = tmp_path / "bf.json"
    ref.write_text(json.dumps({"action": action, "env_id": ENV}))
    constraint = {"cost": "responsiveness", "reference": str(ref), "ratio": 0.001, "every": 1, "episodes": 2}
    cfg = load_config(None, **CONFIG, runs_dir=str(tmp_path), name="r", constraint=constraint)
    run = train(cfg, verbose=0)
    with open(os.path.join(run, CONSTRAINT_LOG)) as fh:
        log = json.load(fh)
    episodes = [
        run_episode(FixedPolicy(np.array(action)), ENV, s, env_kwargs=CONFIG["env_kwargs"]) for s in log["seeds"]
    ]
    resp = np.mean([e.values["responsiveness"] for e in episodes])
    assert log["reference_costs"]["responsiveness"] == pytest.approx(resp, rel=1e-12)
    assert log["limit"] == pytest.approx(0.001 * resp, rel=1e-12)
    assert [m["weight_after"] for m in log["measurements"]] == pytest.approx([0.52, 0.54, 0.56])
    missing = dict(constraint, reference=str(tmp_path / "none.json"))
    with pytest.raises(ValueError, match="none.json"):
        train(load_config(None, **CONFIG, runs_dir=str(tmp_path), name="m", constraint=missing), verbose=0)
    assert not (tmp_path / "m").exists()  # refused before the run directory is made


def _measurements(run: str) -> list[dict]:
    with open(os.path.join(run, CONSTRAINT_LOG)) as fh:
        return json.load(fh)["measurements"]


@pytest.mark.parametrize("cost", ["vibration", "responsiveness"])
def test_each_step_of_the_weight_is_the_rate_times_the_constrained_costs_relative_violation(tmp_path, cost):
    """With a limit near the constrained cost, each step follows that cost, not the other: the
    weight moves by rate x (cost - limit) / limit (clipped to +-1) and stays in [0.01, 0.99]."""
    counts = {"every": 1, "episodes": 2}
    probe = train(
        load_config(
            None, **CONFIG, runs_dir=str(tmp_path), name="probe", constraint={"cost": cost, "limit": 1e6, **counts}
        ),
        verbose=0,
    )
    first = _measurements(probe)[0]
    assert abs(first["vibration"] - first["responsiveness"]) > 0.05 * first[cost]  # apart: a step tells them apart
    limit = 1.2 * first[cost]  # near the constrained cost: steps inside the clip
    rate = 0.3
    constraint = {"cost": cost, "limit": limit, "rate": rate, **counts}
    run = train(load_config(None, **CONFIG, runs_dir=str(tmp_path), name="c", constraint=constraint), verbose=0)
    measured = _measurements(run)
    assert len(measured) == 3
    for m in measured:
        relative = (m[cost] - limit) / limit
        assert abs(relative) < 1  # the proportional region
        expected = min(max(m["weight_before"] + rate * relative, 0.01), 0.99)
        assert m["weight_after"] == pytest.approx(expected, abs=1e-12)
    assert len({round(m["weight_after"] - m["weight_before"], 9) for m in measured}) > 1  # not a fixed step


def test_the_training_envs_reward_with_the_weights_the_log_ends_at(tmp_path):
    """The constrained cost's weight reaches every training env; the other cost gets the rest."""
    from stable_baselines3 import PPO

    from agents.training.constraint import constraint_callback
    from agents.training.train import make_train_env

    constraint = {"cost": "vibration", "limit": 1e-6, "measure": "rollouts"}
    cfg = load_config(None, **CONFIG, runs_dir=str(tmp_path), name="w", constraint=constraint)
    venv = make_train_env(cfg)
    model = PPO("MlpPolicy", venv, seed=0, policy_kwargs=CONFIG["policy_kwargs"], **CONFIG["algo_kwargs"], device="cpu")
    keeper = constraint_callback(cfg.constraint, ENV, cfg.env_kwargs, str(tmp_path), resume=False)
    model.learn(128, callback=keeper)
    last = _measurements(str(tmp_path))[-1]["weight_after"]
    assert last == pytest.approx(0.54)  # 0.5, raised twice by the rate
    for weights in venv.get_attr("reward_weights"):
        assert weights == pytest.approx({"vibration": 0.54, "responsiveness": 0.46}, abs=1e-12)
    venv.close()


def test_a_resumed_run_measures_on_the_uninterrupted_runs_schedule(tmp_path):
    """every: 2 over six rollouts, straight and stopped after three then resumed: the same measurements."""
    base = {**CONFIG, "checkpoint_freq": 64, "runs_dir": str(tmp_path)}
    del base["total_timesteps"]
    constraint = {"cost": "responsiveness", "limit": 1e-6, "every": 2, "episodes": 2}
    straight = train(load_config(None, **base, total_timesteps=384, name="straight", constraint=constraint), verbose=0)
    stopped = train(load_config(None, **base, total_timesteps=192, name="resumed", constraint=constraint), verbose=0)
    resumed = resume(stopped, verbose=0, total_timesteps=384)
    got, want = _measurements(resumed), _measurements(straight)
    assert [m["num_timesteps"] for m in got] == [m["num_timesteps"] for m in want] == [128, 256, 384]
    assert [m["weight_after"] for m in got] == pytest.approx([0.52, 0.54, 0.56])


def test_a_measurement_after_the_checkpoint_is_dropped_and_made_again_on_resume(tmp_path, monkeypatch):
    """A Ctrl-C during PPO's update: its rollout was measured, but the checkpoint goes back to the
    rollout's start. The resumed run measures that rollout once, and ends at the uninterrupted weight."""
    from stable_baselines3 import PPO

    base = {**CONFIG, "checkpoint_freq": 64, "runs_dir": str(tmp_path)}
    constraint = {"cost": "responsiveness", "limit": 1e-6, "measure": "rollouts"}
    update, calls = PPO.train, [0]

    def interrupted_update(self):
        calls[0] += 1
        if calls[0] == 2:
            raise KeyboardInterrupt
        return update(self)

    monkeypatch.setattr(PPO, "train", interrupted_update)
    with pytest.raises(KeyboardInterrupt):
        train(load_config(None, **base, name="r", constraint=constraint), verbose=0)
    run = str(tmp_path / "r")
    assert [m["num_timesteps"] for m in _measurements(run)] == [64, 128]  # the second ran ahead of the checkpoint
    monkeypatch.setattr(PPO, "train", update)
    resume(run, verbose=0)
    measured = _measurements(run)
    assert [m["num_timesteps"] for m in measured] == [64, 128, 192]
    assert [m["weight_after"] for m in measured] == pytest.approx([0.52, 0.54, 0.56])
