"""The ``preference`` kwarg, the multi-objective ids, the observation layout record, the OOD
suite, the preference front and ``jerkadm headroom``."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
import pytest
import yaml

import jerkadm_env  # noqa: F401
from jerkadm_env.control.admittance import LimiterParams
from jerkadm_env.envs import ENV_IDS, MO_ENV_IDS
from jerkadm_env.envs.tuning_env import J_MIN

TABLE1 = LimiterParams.table1()
CN = TABLE1.replace(Jy=TABLE1.J)


def make(env_id="jerkadm/PoleContact-v0", **kw):
    return gym.make(env_id, disable_env_checker=True, **kw)


def play(env, action_or_fn, seed):
    obs, _ = env.reset(seed=seed)
    out = []
    while True:
        a = action_or_fn(len(out)) if callable(action_or_fn) else action_or_fn
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, info))
        if term or trunc:
            return out


# ---------------------------------------------------------------- the kwarg
@pytest.mark.parametrize("bad", [-0.1, 1.01, float("nan"), float("inf"), "rand", "", True, [0.5]])
def test_bad_preference_raises(bad):
    with pytest.raises(ValueError, match="preference"):
        make(preference=bad)


def test_preference_zero_and_one_rank_table1_and_cn_as_the_terms_say():
    """w = 1 is vibration alone: Table 1 vibrates less than cN on the pole and wins; w = 0 is
    responsiveness alone: cN limits less, follows the ideal proxy better, and wins."""
    ret, terms = {}, {}
    for w in (0.0, 1.0):
        for name, lim in (("Table1", TABLE1), ("cN", CN)):
            env = make(preference=w, randomize=False)
            steps = play(env, env.unwrapped.params_to_action(lim), seed=0)
            ret[w, name] = sum(r for _, r, _ in steps)
            terms[w, name] = {
                k: sum(i[f"reward_{k}"] for _, _, i in steps) for k in ("vibration", "responsiveness", "stop")
            }
    for name in ("Table1", "cN"):
        assert ret[1.0, name] == pytest.approx(terms[1.0, name]["vibration"] + terms[1.0, name]["stop"])
        assert ret[0.0, name] == pytest.approx(terms[0.0, name]["responsiveness"] + terms[0.0, name]["stop"])
    assert terms[1.0, "Table1"]["vibration"] > terms[1.0, "cN"]["vibration"] and ret[1.0, "Table1"] > ret[1.0, "cN"]
    assert (
        terms[0.0, "cN"]["responsiveness"] > terms[0.0, "Table1"]["responsiveness"]
        and ret[0.0, "cN"] > ret[0.0, "Table1"]
    )


def test_random_preference_is_drawn_per_episode_into_the_last_entry_and_leaves_the_episode_alone():
    plain, pref = make(), make(preference="random")
    assert pref.observation_space.shape[0] == plain.observation_space.shape[0] + 1
    a = plain.unwrapped.params_to_action(TABLE1)
    ws = []
    for seed in (3, 4):
        p, q = play(plain, a, seed), play(pref, a, seed)
        w = q[0][2]["preference"]
        ws.append(w)
        for (o1, _, i1), (o2, r2, i2) in zip(p, q, strict=True):
            np.testing.assert_array_equal(o1, o2[:-1])
            assert o2[-1] == pytest.approx(w) and i2["preference"] == w
            assert r2 == pytest.approx(
                w * i1["reward_vibration"] + (1 - w) * i1["reward_responsiveness"] + i1["reward_stop"]
            )
    assert ws[0] != ws[1] and all(0.0 <= w <= 1.0 for w in ws)


# ---------------------------------------------------------------- multi-objective face
def test_mo_ids_are_apart_from_the_scalar_ones():
    assert not set(MO_ENV_IDS) & set(ENV_IDS) and "jerkadm/PoleContact-mo-v0" in MO_ENV_IDS


@pytest.mark.parametrize(
    "env_id, limiter, w",
    [("PoleContact", None, 0.3), ("HandGuide", TABLE1.replace(J=J_MIN, Jy=J_MIN, P=5.0 / J_MIN), 0.7)],
)
def test_linear_reward_of_the_mo_env_is_the_scalar_env_at_that_preference(env_id, limiter, w):
    """Over a whole episode (the HandGuide one ends in a protective stop: its penalty counts once)."""
    import mo_gymnasium as mo_gym
    from mo_gymnasium.wrappers import LinearReward

    mo_env = mo_gym.make(f"jerkadm/{env_id}-mo-v0", randomize=False)
    assert mo_env.unwrapped.reward_space.shape == (2,)
    lin = LinearReward(mo_env, weight=np.array([w, 1.0 - w]))
    scalar = make(f"jerkadm/{env_id}-v0", preference=w, randomize=False)
    rng = np.random.default_rng(0)
    acts = [rng.uniform(-1, 1, 5).astype(np.float32) for _ in range(100)]
    policy = (lambda k: acts[k]) if limiter is None else scalar.unwrapped.params_to_action(limiter)
    a, b = play(lin, policy, 5), play(scalar, policy, 5)
    assert len(a) == len(b)
    for (_, r1, i1), (_, r2, _) in zip(a, b, strict=True):
        assert r1 == pytest.approx(r2, abs=1e-9)
        assert np.all(i1["vector_reward"] <= 0.0)
    if limiter is not None:
        assert b[-1][2]["termination_reason"].startswith("protective stop")
        assert a[-1][2]["vector_reward"] == pytest.approx(
            [
                a[-1][2]["reward_vibration"] + a[-1][2]["reward_stop"],
                a[-1][2]["reward_responsiveness"] + a[-1][2]["reward_stop"],
            ]
        )


def test_mo_env_refuses_weights():
    with pytest.raises(ValueError, match="no reward weights"):
        gym.make("jerkadm/PoleContact-mo-v0", preference=0.5)


# ---------------------------------------------------------------- observation layout
def test_a_run_is_refused_on_another_observation_layout(tiny_run, tmp_path):
    import shutil

    from agents.evaluation.evaluate import ObservationLayoutError, load_run, run_episode

    with open(os.path.join(tiny_run, "config.yaml")) as fh:
        cfg = yaml.safe_load(fh)
    assert cfg["obs_layout"]["size"] == 89 and cfg["obs_layout"]["preference"] is False
    pol = load_run(tiny_run)
    with pytest.raises(ObservationLayoutError, match="size 89.*size 90"):
        run_episode(pol, "jerkadm/PoleContact-v0", 0, env_kwargs={"preference": 0.5})
    old = tmp_path / "old"
    shutil.copytree(tiny_run, old)
    cfg["obs_layout"]["version"] = 0
    with open(old / "config.yaml", "w") as fh:
        yaml.safe_dump(cfg, fh)
    with pytest.raises(ObservationLayoutError, match="version 0"):
        load_run(str(old))


def test_a_run_is_refused_for_another_decision_delay(tiny_run, tmp_path):
    """The run records the tick at which its decisions took effect; an env that applies them at
    another tick, or a run recorded before decisions were delayed, is refused by name."""
    import shutil

    from agents.evaluation.evaluate import ObservationLayoutError, load_run, run_episode
    from jerkadm_env.envs.tuning_env import DEFAULT_DECISION_DELAY

    with open(os.path.join(tiny_run, "config.yaml")) as fh:
        cfg = yaml.safe_load(fh)
    assert cfg["obs_layout"]["decision_delay"] == DEFAULT_DECISION_DELAY
    pol = load_run(tiny_run)
    run_episode(pol, "jerkadm/PoleContact-v0", 0)  # the default contract: accepted
    with pytest.raises(ObservationLayoutError, match=f"decision_delay {DEFAULT_DECISION_DELAY} ticks.*tick 3"):
        run_episode(pol, "jerkadm/PoleContact-v0", 0, env_kwargs={"decision_delay": 3})
    old = tmp_path / "old"
    shutil.copytree(tiny_run, old)
    del cfg["obs_layout"]["decision_delay"]
    with open(old / "config.yaml", "w") as fh:
        yaml.safe_dump(cfg, fh)
    with pytest.raises(ObservationLayoutError, match="decision_delay 0 ticks"):
        run_episode(load_run(str(old)), "jerkadm/PoleContact-v0", 0)


# ---------------------------------------------------------------- suites, front, headroom
def test_ood_suite_runs_and_an_unknown_suite_lists_the_known_ones(tiny_run, tmp_path, capsys):
    from agents.cli import main

    assert main(["evaluate", "--suite", "nope"]) == 2
    assert "ood" in capsys.readouterr().err
    out = tmp_path / "ood"
    assert main(["evaluate", "--run", tiny_run, "--suite", "ood", "--episodes", "1", "--out", str(out)]) == 0
    table = (out / "suite_ood.md").read_text()
    conditions = (
        "deadtime 9 ms",
        "deadtime 12 ms",
        "servo 10 Hz",
        "PoleContact friction 3x",
        "pole 2.5x",
        "pole 0.3x",
        "grasp 5000 N/m",
        "HandGuide friction 3x",
    )
    for cond in conditions:
        assert cond in table
    assert table.count("| Table1 |") == len(conditions) and "stopped episodes" in table


def test_each_ood_condition_plays_the_best_fixed_searched_on_its_env(tmp_path):
    from agents.evaluation.evaluate import SUITES, own_best_fixed
    from agents.evaluation.policies import BestFixed, Table1

    fixed = {}
    for env_id, a in (("jerkadm/PoleContact-v0", 0.1), ("jerkadm/HandGuide-v0", -0.3)):
        path = tmp_path / f"{env_id.split('/')[1]}.json"
        path.write_text(json.dumps({"name": "BestFixed", "env_id": env_id, "env_kwargs": {}, "action": [a] * 5}))
        fixed[env_id] = BestFixed.load(str(path))
        assert fixed[env_id].searched_on == env_id
    t1 = Table1()
    both = [t1, *fixed.values()]
    for cond in SUITES["ood"]:  # a general tuner's: the condition's own BestFixed beside the rest, never another's
        assert own_best_fixed(both, cond.env_id) == [t1, fixed[cond.env_id]]
    alone = [t1, fixed["jerkadm/PoleContact-v0"]]  # one BestFixed plays every condition, as before
    assert all(own_best_fixed(alone, cond.env_id) == alone for cond in SUITES["ood"])


@pytest.fixture(scope="module")
def preference_run(tmp_path_factory):
    from agents.training.train import TrainConfig, train

    cfg = TrainConfig(
        env_id="jerkadm/PoleContact-v0",
        n_envs=2,
        total_timesteps=64,
        env_kwargs={"preference": "random"},
        algo_kwargs={"n_steps": 32, "batch_size": 32},
        eval_freq=0,
        progress_bar=False,
        runs_dir=str(tmp_path_factory.mktemp("runs")),
        name="pref",
    )
    return train(cfg, verbose=0)


def test_front_is_drawn_at_each_preference(preference_run, tmp_path):
    from agents.cli import main
    from agents.search.best_fixed import tune_fixed

    bf = tmp_path / "bf_w0.json"
    tune_fixed(
        "jerkadm/PoleContact-v0",
        80,
        env_kwargs={"preference": 0.0},
        episodes_per_trial=1,
        batch=2,
        out=str(bf),
        verbose=False,
    )
    out = tmp_path / "front"
    assert (
        main(
            [
                "evaluate",
                "--run",
                preference_run,
                "--best-fixed",
                str(bf),
                "--preference",
                "0",
                "1",
                "--episodes",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert (out / "front.png").stat().st_size > 0
    names = {row.split(",")[0] for row in (out / "summary.csv").read_text().splitlines()[1:]}
    assert names == {"pref w=0", "pref w=1", "BestFixed w=0", "Table1", "SimpleJerk"}
    assert main(["evaluate", "--run", preference_run, "--preference", "1.5", "--episodes", "1"]) == 2


def test_headroom_end_to_end_on_two_seeds(tiny_run, tmp_path, capsys):
    from agents.cli import main
    from agents.search.best_fixed import tune_fixed

    bf = tmp_path / "bf.json"
    tune_fixed("jerkadm/PoleContact-v0", 80, env_kwargs={}, episodes_per_trial=1, batch=2, out=str(bf), verbose=False)
    out = tmp_path / "head"
    assert (
        main(
            [
                "headroom",
                "--env",
                "jerkadm/PoleContact-v0",
                "--seeds",
                "2",
                "--trials",
                "4",
                "--run",
                tiny_run,
                "--best-fixed",
                str(bf),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    doc = json.loads((out / "headroom.json").read_text())
    assert len(doc["per_seed"]) == 2 and "pooled_fraction" in doc
    for row in doc["per_seed"]:
        assert row["oracle"] >= max(row["Table1"], row["BestFixed"]) - 1e-9  # both are among its trials
        assert "captured_fraction" in row and row["tuner_minus_oracle"] == pytest.approx(row["tuner"] - row["oracle"])
    assert "pooled captured fraction" in capsys.readouterr().out


def test_quickstart_config_is_the_shipped_yaml():
    from agents.cli.quickstart import QUICKSTART_CONFIG
    from agents.training.train import TrainConfig, load_config

    path = os.path.join(os.path.dirname(__file__), "..", "configs", "ppo_pole_fast.yaml")
    want = {k: v for k, v in vars(load_config(path)).items() if k != "progress_bar"}
    have = {k: v for k, v in vars(TrainConfig(**QUICKSTART_CONFIG)).items() if k != "progress_bar"}
    assert have == want


def test_the_best_fixed_files_rebuilt_from_a_study_set_its_recorded_limiters_in_the_env(tmp_path, monkeypatch):
    """``preference_study.py --write-bf`` turns a study's recorded limiters into BestFixed files: the
    env, played with each file's action at its w, puts that limiter in force (the codec's inverse
    checked through the env, which decodes the action itself), and the committed files are these."""
    import importlib.util

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    monkeypatch.syspath_prepend(os.path.join(repo, "scripts"))  # its sibling tuner_study, as when run
    spec = importlib.util.spec_from_file_location(
        "preference_study", os.path.join(repo, "scripts", "preference_study.py")
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    study = os.path.join(repo, "results", "preference_front_pole.json")
    with open(study) as fh:
        recorded = json.load(fh)["best_fixed_limiters"]
    paths = module.write_best_fixed(study, str(tmp_path))
    assert len(paths) == len(recorded) == 5
    for path in paths:
        with open(path) as fh:
            doc = json.load(fh)
        w = doc["env_kwargs"]["preference"]
        want = recorded[f"{w:g}"]
        env = make(preference=w, episode_seconds=0.2)
        _, _, info = play(env, np.asarray(doc["action"], dtype=np.float32), seed=0)[0]
        for key in ("J", "Jy", "Js", "P", "H"):
            assert info[key] == pytest.approx(want[key], rel=1e-6), (w, key)
        with open(os.path.join(repo, "results", "preference_bf", os.path.basename(path))) as fh:
            committed = json.load(fh)
        assert committed["action"] == doc["action"] and committed["limiter"] == want
