"""Agents: training, baselines, BestFixed search and evaluation, end to end (small)."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
import pytest
import yaml

from agents.evaluation.evaluate import evaluate, load_run, markdown_table, pareto_front, run_episode, write_outputs
from agents.evaluation.policies import BASELINES, BestFixed, FixedPolicy, SimpleJerk, Table1
from agents.search.best_fixed import tune_fixed
from agents.training.train import load_config, train
from jerkadm_env.control.admittance import LimiterParams
from jerkadm_env.envs import EVAL_SEEDS

ENV = "jerkadm/PoleContact-v0"
#: Batches of 2 trials of 2 episodes (80 env steps a trial): a search that ends in seconds.
SMALL_SEARCH = {"batch": 2, "episodes_per_trial": 2}


def test_bad_configs_get_clear_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("algo: ppo\nenv_id: jerkadm/PoleContact-v0\nlearning_rat: 0.1\n")
    with pytest.raises(ValueError, match=r"unknown config key\(s\) \['learning_rat'\].*valid keys"):
        load_config(str(bad))
    with pytest.raises(ValueError, match="algo must be one of"):
        load_config(None, algo="dqn")
    with pytest.raises(ValueError, match="evaluation seeds"):
        load_config(None, seed=EVAL_SEEDS[0])
    (tmp_path / "list.yaml").write_text("- a\n- b\n")
    with pytest.raises(ValueError, match="mapping"):
        load_config(str(tmp_path / "list.yaml"))


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    cfg = load_config(
        os.path.join(os.path.dirname(__file__), "..", "configs", "ppo_pole.yaml"),
        total_timesteps=300,
        runs_dir=str(runs),
        name="tiny",
        progress_bar=False,
    )
    cfg.algo_kwargs = {**cfg.algo_kwargs, "n_steps": 128}
    cfg.eval_freq, cfg.n_eval_episodes, cfg.checkpoint_freq = 256, 1, 256
    return train(cfg, verbose=0)


def test_training_run_writes_its_directory(trained_run):
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "git_commit.txt", "evaluations.npz"):
        assert os.path.exists(os.path.join(trained_run, name)), name
    assert os.listdir(os.path.join(trained_run, "checkpoints"))
    assert os.listdir(os.path.join(trained_run, "tensorboard"))
    with open(os.path.join(trained_run, "config.yaml")) as fh:
        cfg = yaml.safe_load(fh)
    assert cfg["env_id"] == ENV and cfg["name"] == "tiny" and cfg["n_envs"] == 2  # SubprocVecEnv was used
    evals = np.load(os.path.join(trained_run, "evaluations.npz"))
    assert len(evals["results"]) >= 1


def test_saved_model_loads_and_evaluates(trained_run):
    pol = load_run(trained_run, name="tiny")
    ep = run_episode(pol, ENV, EVAL_SEEDS[0])
    assert ep.values["steps"] > 0 and np.isfinite(ep.values["return"])
    from stable_baselines3.common.evaluation import evaluate_policy

    env = gym.make(ENV)
    mean, _ = evaluate_policy(pol, env, n_eval_episodes=1)
    assert np.isfinite(mean)


def test_the_validation_best_is_a_run_that_replays_its_validation_return(trained_run):
    """best/ holds the policy chosen on VALIDATION_SEEDS with the statistics it was chosen with."""
    from jerkadm_env.envs import VALIDATION_SEEDS

    best = os.path.join(trained_run, "best")
    with open(os.path.join(best, "selection.json")) as fh:
        sel = json.load(fh)
    assert sel["validation_seeds"] == [VALIDATION_SEEDS[0]] and 0 < sel["num_timesteps"] <= 300 + 256
    evals = np.load(os.path.join(trained_run, "evaluations.npz"))
    assert sel["mean_validation_return"] == pytest.approx(float(np.max(evals["results"].mean(axis=1))))
    pol = load_run(best)
    with open(os.path.join(best, "config.yaml")) as fh:
        env_kwargs = yaml.safe_load(fh)["env_kwargs"]
    ep = run_episode(pol, ENV, VALIDATION_SEEDS[0], env_kwargs=env_kwargs)
    # the evaluation's VecEnv hands rewards on as float32: equal to float32's precision
    assert ep.values["return"] == pytest.approx(sel["mean_validation_return"], rel=1e-6)


@pytest.mark.parametrize("name", list(BASELINES))
def test_each_baseline_goes_through_evaluate_policy(name):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    pol = BASELINES[name]()
    venv = DummyVecEnv([lambda: gym.make(ENV, **pol.env_kwargs)] * 2)
    mean, std = evaluate_policy(pol, venv, n_eval_episodes=2)
    assert np.isfinite(mean)


def test_baselines_set_the_papers_parameters():
    env = gym.make(ENV).unwrapped
    t1 = env.action_to_params(Table1().action)
    assert float(t1.J) == pytest.approx(300.0, rel=1e-4) and float(t1.Jy) == pytest.approx(30.0, rel=1e-4)
    cn = env.action_to_params(SimpleJerk().action)
    assert float(cn.Jy) == float(cn.J)
    assert BASELINES["Linear"]().env_kwargs == {"variant": "linear"}
    actions, _ = Table1().predict(np.zeros((3, env.observation_space.shape[0])))
    assert actions.shape == (3, 5)


def test_tune_fixed_with_sqlite_storage(tmp_path):
    out = tmp_path / "best.json"
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    res = tune_fixed(ENV, 200, seed=1, storage=storage, out=str(out), verbose=False, **SMALL_SEARCH)
    assert res["env_steps"] >= 200 and res["trials"] >= 2 and res["storage"] == storage
    assert os.path.exists(tmp_path / "shared.db")
    doc = json.loads(out.read_text())
    best = BestFixed.load(str(out))
    np.testing.assert_allclose(best.action, doc["action"])
    LimiterParams(**doc["limiter"])  # a valid limiter
    # a second process resuming the same study sees the first one's trials
    again = tune_fixed(ENV, res["env_steps"] + 1, seed=1, storage=storage, verbose=False, **SMALL_SEARCH)
    assert again["trials"] > res["trials"]


def test_evaluation_table_has_a_row_for_every_policy(tmp_path):
    policies = [Table1(), SimpleJerk(), BASELINES["Linear"](), FixedPolicy(np.zeros(5, np.float32), name="Zero")]
    episodes = evaluate(policies, [ENV], EVAL_SEEDS[:2], verbose=False)
    rows = write_outputs(episodes, str(tmp_path))
    assert [r["policy"] for r in rows] == ["Table1", "SimpleJerk", "Linear", "Zero"]
    for r in rows:
        assert r["return_lo"] <= r["return"] <= r["return_hi"]
    table = markdown_table(rows)
    assert all(f"| {p} |" in table for p in ("Table1", "SimpleJerk", "Linear", "Zero"))
    for name in ("summary.md", "summary.csv", "results.csv", "pareto.png", "traces_PoleContact-v0.png"):
        assert (tmp_path / name).exists(), name
    by = {r["policy"]: r for r in rows}
    assert by["SimpleJerk"]["bounces"] > by["Table1"]["bounces"]  # Exp II seen through the evaluator


def test_pareto_front():
    pts = np.array([[1.0, 5.0], [2.0, 2.0], [3.0, 3.0], [5.0, 1.0], [2.0, 6.0]])
    assert pareto_front(pts).tolist() == [0, 1, 3]


def test_tune_fixed_is_reproducible_in_one_process():
    a = tune_fixed(ENV, 240, seed=3, verbose=False, **SMALL_SEARCH)
    b = tune_fixed(ENV, 240, seed=3, verbose=False, **SMALL_SEARCH)
    assert a["action"] == b["action"] and a["storage"] is None
    assert a["train_return"] >= -1e9 and a["env_steps"] >= 240


def test_tune_fixed_parallel_workers_share_one_study(tmp_path):
    import optuna

    res = tune_fixed(ENV, 320, seed=2, out=str(tmp_path / "bf.json"), n_workers=2, verbose=False, **SMALL_SEARCH)
    assert res["n_workers"] == 2 and res["env_steps"] >= 320
    assert res["env_steps"] <= 320 + 2 * 2 * 80  # at most one batch (2 trials of 80 steps) per worker past the budget
    trials = optuna.load_study(study_name=res["study_name"], storage=res["storage"]).trials
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in trials)
    first = [trials[0].params[f"a{i}"] for i in range(5)]
    np.testing.assert_allclose(first, Table1().action, atol=1e-6)  # the search starts at Table 1
    with pytest.raises(ValueError, match="needs a storage"):
        tune_fixed(ENV, 100, n_workers=2, verbose=False)


def test_sac_config_trains_and_loads(tmp_path):
    cfg = load_config(
        os.path.join(os.path.dirname(__file__), "..", "configs", "sac_mixed.yaml"),
        total_timesteps=200,
        runs_dir=str(tmp_path),
        name="sac",
        progress_bar=False,
        n_envs=1,
    )
    cfg.algo_kwargs = {**cfg.algo_kwargs, "learning_starts": 100}
    cfg.eval_freq = cfg.checkpoint_freq = 0
    run = train(cfg, verbose=0)
    pol = load_run(run)
    action, _ = pol.predict(np.zeros(gym.make("jerkadm/Mixed-v0").observation_space.shape, np.float32))
    assert action.shape == (5,) and np.all(np.abs(action) <= 1.0)


def test_training_evaluations_replay_the_same_validation_episodes():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.training.train import make_env_fn
    from jerkadm_env.envs import VALIDATION_SEEDS

    assert not set(VALIDATION_SEEDS) & set(EVAL_SEEDS)
    venv = DummyVecEnv([make_env_fn(ENV, {}, 0, 0, eval_seeds=VALIDATION_SEEDS)])
    first = evaluate_policy(Table1(), venv, n_eval_episodes=2, return_episode_rewards=True)[0]
    venv.env_method("restart")
    again = evaluate_policy(Table1(), venv, n_eval_episodes=2, return_episode_rewards=True)[0]
    assert first == again
    direct = [total for total, _ in (run_episode_returns(s) for s in VALIDATION_SEEDS[:2])]
    np.testing.assert_allclose(first, direct, rtol=1e-6)  # episode i is VALIDATION_SEEDS[i]


def run_episode_returns(seed):
    ep = run_episode(Table1(), ENV, seed)
    return ep.values["return"], ep


def test_native_training_wraps_each_env_in_one_monitor_only(tmp_path):
    """The native vector env's evaluation env gets a VecMonitor and no Monitor inside it, so SB3 does
    not warn of a doubled wrapping in the middle of the quickstart's output."""
    import warnings

    from agents.training.train import TrainConfig, train

    cfg = TrainConfig(
        env_id=ENV,
        n_envs=2,
        vec_env="native",
        total_timesteps=64,
        algo_kwargs={"n_steps": 32, "batch_size": 32},
        eval_freq=32,
        n_eval_episodes=1,
        progress_bar=False,
        runs_dir=str(tmp_path),
        name="monitor",
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        train(cfg, verbose=0)
    assert not [w for w in caught if "Monitor" in str(w.message)], [str(w.message) for w in caught]


SHIPPED_BEST_FIXED = os.path.join(os.path.dirname(__file__), "..", "models", "pole", "best_fixed_PoleContact-v0.json")


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_policy_started_at_best_fixed_acts_as_best_fixed(algo):
    """init_action: the new policy's mean is BestFixed's action, so its first episode is BestFixed's."""
    from agents.training.config import algorithm_class
    from agents.training.train import read_init_action, start_at_action
    from jerkadm_env.envs import VALIDATION_SEEDS

    cfg = load_config(None, env_id=ENV, algo=algo, init_action=SHIPPED_BEST_FIXED)
    action = read_init_action(cfg)
    env = gym.make(ENV)
    model = algorithm_class(algo)("MlpPolicy", env, seed=0, device="cpu")
    start_at_action(model, action)
    # exact where the hidden layers are zero (zero input, zero biases), near it everywhere else
    zero, _ = model.predict(np.zeros(env.observation_space.shape, np.float32), deterministic=True)
    np.testing.assert_allclose(zero, action, atol=2e-4)
    best = BestFixed.load(SHIPPED_BEST_FIXED)
    returns = {}
    for name, policy in (("started", model), ("BestFixed", best)):
        obs, _ = env.reset(seed=VALIDATION_SEEDS[0])
        total, done, worst = 0.0, False, 0.0
        while not done:
            act, _ = policy.predict(obs, deterministic=True)
            worst = max(worst, float(np.max(np.abs(np.asarray(act) - action))))
            obs, reward, terminated, truncated, _ = env.step(act)
            total += float(reward)
            done = terminated or truncated
        returns[name] = (total, worst)
    assert returns["started"][1] < 0.05  # within 0.05 of BestFixed's action at every step
    assert abs(returns["started"][0] - returns["BestFixed"][0]) < 0.05 * abs(returns["BestFixed"][0])


def test_init_action_is_refused_by_name_when_it_cannot_apply(tmp_path):
    from agents.common.errors import UsageError
    from agents.training.train import read_init_action, start_at_action

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"env_id": ENV, "action": [0.0, float("nan"), 0.0, 0.0, 0.0]}))
    with pytest.raises(UsageError, match=r"\[-1, 1\]"):
        read_init_action(load_config(None, env_id=ENV, init_action=str(bad)))
    with pytest.raises(UsageError, match="not a BestFixed JSON"):
        read_init_action(load_config(None, env_id=ENV, init_action=str(tmp_path / "missing.json")))
    with pytest.raises(ValueError, match="exclude"):
        load_config(None, init_action=SHIPPED_BEST_FIXED, init_from="models/pole")
    # a start given alone replaces the config's other one (--init-from over a config that starts at an action)
    configs = os.path.join(os.path.dirname(__file__), "..", "configs")
    first = load_config(os.path.join(configs, "shipped_pole.yaml"), init_from="models/pole")
    assert (first.init_from, first.init_action) == ("models/pole", None)
    second = load_config(os.path.join(configs, "shipped_pole_finetune.yaml"), init_action=SHIPPED_BEST_FIXED)
    assert (second.init_from, second.init_action) == (None, SHIPPED_BEST_FIXED)
    with pytest.raises(ValueError, match="must name"):  # an unset shell variable does not drop the config's start
        load_config(os.path.join(configs, "shipped_pole.yaml"), init_from="")
    both = tmp_path / "both.yaml"
    both.write_text(f"init_from: models/pole\ninit_action: {SHIPPED_BEST_FIXED}\n")
    with pytest.raises(ValueError, match="exclude"):  # a config that names both is refused, whatever is given
        load_config(str(both), init_from="models/pole_base")
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make(ENV, per_joint=True), device="cpu")
    with pytest.raises(UsageError, match="5 numbers for an action space of 30"):
        start_at_action(model, read_init_action(load_config(None, env_id=ENV, init_action=SHIPPED_BEST_FIXED)))


def test_the_multi_tensor_adam_default_trains_the_same_weights(tmp_path):
    """jerkadm train's foreach Adam (faster on the CPU) gives the weights of torch's per-tensor loop, bit for bit."""
    import torch

    from agents.training.config import SB3_ON_POLICY_ADAM_EPS, policy_kwargs

    base = load_config(
        None,
        env_id=ENV,
        n_envs=2,
        total_timesteps=128,
        algo_kwargs={"n_steps": 32, "batch_size": 32, "n_epochs": 2},
        eval_freq=0,
        progress_bar=False,
        runs_dir=str(tmp_path),
    )
    assert policy_kwargs(base)["optimizer_kwargs"] == {"eps": SB3_ON_POLICY_ADAM_EPS, "foreach": True}
    per_tensor = {"optimizer_kwargs": {"eps": SB3_ON_POLICY_ADAM_EPS, "foreach": False}}
    weights = {}
    for name, kwargs in (("foreach", {}), ("per_tensor", per_tensor)):
        cfg = load_config(None, **{**base.__dict__, "name": name, "policy_kwargs": kwargs})
        model = load_run(train(cfg, verbose=0)).model
        assert model.policy.optimizer.defaults["foreach"] is (name == "foreach")
        weights[name] = torch.cat([p.detach().flatten() for p in model.policy.parameters()])
    assert torch.equal(weights["foreach"], weights["per_tensor"])
    assert not torch.equal(weights["foreach"], torch.zeros_like(weights["foreach"]))
