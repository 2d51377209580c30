"""jerkadm distill: one general tuner that acts, on each task, as that task's teacher does."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.cli.main import main as cli
from agents.evaluation.policies import FixedPolicy
from agents.training import distill as distill_module
from agents.training.distill import DISTILL_RECORD, DistillConfig, DistillError, distill
from agents.training.runs import load_run
from jerkadm_env.envs import EVAL_SEEDS, TRAIN_SEED_LIMIT, VALIDATION_SEEDS
from jerkadm_env.envs.tuning_env import observation_layout

#: Short episodes (10 env steps) keep the test to seconds; on the paper's nominal setting, so that a
#: few episodes (which differ in their noise only) cover the states of a new one.
SHORT = {"episode_seconds": 1.0, "randomize": False}
#: Two constant teachers, far from each other and from Table 1's action, in action units.
POLE_ACTION = np.array([0.6, -0.4, 0.3, -0.7, 0.5], dtype=np.float32)
CIRCLE_ACTION = -POLE_ACTION
#: How close the student's action must come to its teacher's (action units of [-1, 1]).
IMITATION_TOLERANCE = 0.05


def _teachers() -> dict:
    return {
        "jerkadm/PoleContact-v0": FixedPolicy(POLE_ACTION, name="pole constant", env_kwargs=SHORT),
        "jerkadm/Circle6D-v0": FixedPolicy(CIRCLE_ACTION, name="circle constant", env_kwargs=SHORT),
    }


def _assert_plays(student, env, obs, want: np.ndarray) -> None:
    """Play ``env`` on from ``obs`` with the student's deterministic actions, each within
    IMITATION_TOLERANCE of ``want``; close the env."""
    for _ in range(10):
        action = student.predict(obs, deterministic=True)[0]
        assert np.max(np.abs(action - want)) < IMITATION_TOLERANCE, (env.spec.id, action, want)
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break
    env.close()


def test_the_student_plays_each_tasks_teacher_on_episodes_it_never_saw(tmp_path):
    out = distill(
        DistillConfig(teachers={}, seed=0, iterations=1, episodes=3, epochs=300),
        str(tmp_path / "student"),
        verbose=False,
        policies=_teachers(),
    )
    student = load_run(out)
    assert student.env_id == "jerkadm/Mixed-v0"
    student.check_env(gym.make("jerkadm/Mixed-v0"))  # its observation layout and decision delay are the env's
    with open(os.path.join(out, DISTILL_RECORD)) as fh:
        record = json.load(fh)
    assert [row["player"] for row in record["history"]] == ["teacher", "student"]
    assert record["history"][-1]["pairs"] == 2 * 2 * 3 * 10  # 2 tasks, 2 passes, 3 episodes of 10 steps
    for env_id, want in (("jerkadm/PoleContact-v0", POLE_ACTION), ("jerkadm/Circle6D-v0", CIRCLE_ACTION)):
        env = gym.make(env_id, **SHORT)
        obs, _ = env.reset(seed=TRAIN_SEED_LIMIT - 1)  # a training seed the draws below it hardly reach
        _assert_plays(student, env, obs, want)


def test_a_distillation_is_the_same_for_the_same_seed_and_never_plays_held_out_seeds(tmp_path, monkeypatch):
    played: list[int] = []
    reset = gym.Env.reset

    def spy(self, *, seed=None, options=None):
        played.append(seed)
        return reset(self, seed=seed, options=options)

    monkeypatch.setattr(gym.Env, "reset", spy)
    weights = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        out = distill(
            DistillConfig(teachers={}, seed=seed, iterations=1, episodes=1, epochs=3),
            str(tmp_path / name),
            verbose=False,
            policies=_teachers(),
        )
        weights.append(load_run(out).model.policy.state_dict())
    for key, value in weights[0].items():
        assert torch.equal(value, weights[1][key]), key
    assert any(not torch.equal(value, weights[2][key]) for key, value in weights[0].items())  # another seed
    seeds = [s for s in played if s is not None]
    assert seeds and all(0 <= s < TRAIN_SEED_LIMIT for s in seeds)
    assert not set(seeds) & (set(EVAL_SEEDS) | set(VALIDATION_SEEDS))


class _CountingTeacher(FixedPolicy):
    """A constant teacher that counts the observations it labels."""

    calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        return super().predict(observation, state, episode_start, deterministic)


def test_the_teacher_plays_first_then_the_student_plays_and_the_teacher_labels_its_states(tmp_path, monkeypatch):
    from jerkadm_env.envs.tuning_env import JerkAdmittanceTuningEnv

    stepped, acted = [], []
    step, act = JerkAdmittanceTuningEnv.step, distill_module._Student.act

    def spy_step(self, action):
        stepped.append(np.array(action, dtype=np.float64))
        return step(self, action)

    def spy_act(self, obs):
        acted.append(np.array(act(self, obs), dtype=np.float64))
        return acted[-1]

    monkeypatch.setattr(JerkAdmittanceTuningEnv, "step", spy_step)
    monkeypatch.setattr(distill_module._Student, "act", spy_act)
    teacher = _CountingTeacher(POLE_ACTION, name="pole constant", env_kwargs=SHORT)
    distill(
        DistillConfig(teachers={}, seed=0, iterations=2, episodes=1, epochs=2),
        str(tmp_path / "s"),
        verbose=False,
        policies={"jerkadm/PoleContact-v0": teacher},
    )
    assert len(stepped) == 3 * 10 and teacher.calls == 3 * 10  # every state labelled, the student's too
    assert all(np.array_equal(a, POLE_ACTION.astype(np.float64)) for a in stepped[:10])  # the teacher played first
    assert len(acted) == 20 and all(np.array_equal(a, b) for a, b in zip(stepped[10:], acted, strict=True))
    assert not np.allclose(acted[0], POLE_ACTION)  # the student's own actions (2 epochs: far from it)


def test_teachers_that_need_different_env_kwargs_or_an_out_that_holds_files_are_refused(tmp_path):
    other = {"jerkadm/Circle6D-v0": FixedPolicy(CIRCLE_ACTION, env_kwargs={**SHORT, "max_param_rate": 0.5})}
    with pytest.raises(DistillError, match="different env kwargs"):
        distill(DistillConfig(teachers={}), str(tmp_path / "a"), policies={**_teachers(), **other})
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    with pytest.raises(DistillError, match="not an empty directory"):
        distill(DistillConfig(teachers={}), str(busy), policies=_teachers())
    assert os.listdir(busy) == ["notes.txt"] and not os.path.exists(tmp_path / "a")


@pytest.mark.parametrize(
    "text, message",
    [
        ("teachers: [models/pole]\n", "teachers must map env ids"),
        ("teachers: {a: [1\n", "not valid YAML"),
        ("teachers: {jerkadm/PoleContact-v0: models/pole}\nseed: -1\n", "seed must be an integer"),
        ("teachers: {jerkadm/PoleContact-v0: models/pole}\nlog_std_init: x\n", "log_std_init must be a finite"),
        ("teachers: {jerkadm/PoleContact-v0: models/pole}\nepisode: 3\n", "unknown key(s) ['episode']"),
    ],
)
def test_a_bad_distillation_config_ends_in_one_line(tmp_path, capsys, monkeypatch, text, message):
    monkeypatch.chdir(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert cli(["distill", "--config", str(path), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("jerkadm distill: error:") and message in err and "\n" not in err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--teacher", "models/pole"], "a teacher is ENV_ID=RUN_DIR"),
        (["--teacher", "jerkadm/Mixed-v0=models/mixed"], "one task of jerkadm/Mixed-v0"),
        (["--teacher", "jerkadm/PoleContact-v0=no/such/run"], "run directory not found"),
        ([], "no teacher"),
        (["--teacher", "jerkadm/PoleContact-v0=models/pole", "--episodes", "0"], "episodes must be an integer >= 1"),
        (
            ["--teacher", "jerkadm/PoleContact-v0=models/pole", "--learning-rate", "nan"],
            "learning_rate must be a finite",
        ),
        (
            ["--teacher", "jerkadm/PoleContact-v0=models/pole", "--iterations", "-1"],
            "iterations must be an integer >= 0",
        ),
    ],
)
def test_distill_refuses_bad_teachers_in_one_line(tmp_path, capsys, argv, message):
    assert cli(["distill", *argv, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("jerkadm distill: error:") and message in err and "\n" not in err
    assert not os.path.exists(tmp_path / "x")


def test_a_teacher_flag_replaces_that_envs_teacher_of_the_config(tmp_path, monkeypatch):
    """``--teacher ENV_ID=RUN`` replaces the config's teacher of that env and keeps the others (the
    README's path: each teacher fine-tuned on your robot, the rest as shipped)."""
    monkeypatch.chdir(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    )  # the config's paths are the repository's
    out = tmp_path / "student"
    argv = ["distill", "--config", "configs/distill_general.yaml", "--teacher", "jerkadm/PoleContact-v0=models/circle"]
    argv += ["--iterations", "0", "--episodes", "1", "--epochs", "1", "--out", str(out)]
    assert cli(argv) == 0
    with open(out / DISTILL_RECORD) as fh:
        record = json.load(fh)
    runs = {env_id: t["run"] for env_id, t in record["teachers"].items()}
    assert runs == {
        "jerkadm/PoleContact-v0": "models/circle",
        "jerkadm/HandGuide-v0": "models/mixed",
        "jerkadm/Circle6D-v0": "models/circle",
    }
    assert record["config"]["iterations"] == 0 and record["config"]["episodes"] == 1
    assert cli(argv) == 2  # an --out that holds a model is refused, not overwritten


def test_a_preference_student_plays_each_trade_offs_teacher(tmp_path):
    """Teachers keyed ``ENV_ID@W`` make one tuner of that task conditioned on the observed w: at each
    teacher's w it plays that teacher's action, on episodes it never saw."""
    out = distill(
        DistillConfig(teachers={}, seed=0, iterations=1, episodes=3, epochs=300),
        str(tmp_path / "student"),
        verbose=False,
        policies={
            "jerkadm/PoleContact-v0@0": FixedPolicy(POLE_ACTION, env_kwargs=SHORT),
            "jerkadm/PoleContact-v0@1": FixedPolicy(CIRCLE_ACTION, env_kwargs=SHORT),
        },
    )
    student = load_run(out)
    assert student.env_id == "jerkadm/PoleContact-v0" and student.trained_preference == "random"
    for w, want in ((0.0, POLE_ACTION), (1.0, CIRCLE_ACTION)):
        env = gym.make("jerkadm/PoleContact-v0", preference=w, **SHORT)
        student.check_env(env)
        obs, _ = env.reset(seed=TRAIN_SEED_LIMIT - 1)
        assert obs[-1] == w  # the observed trade-off
        _assert_plays(student, env, obs, want)


@pytest.mark.parametrize(
    "keys, message",
    [
        (["jerkadm/PoleContact-v0@0", "jerkadm/Circle6D-v0"], "must all be of one task"),
        (["jerkadm/PoleContact-v0@0", "jerkadm/Circle6D-v0@1"], "must all be of one task"),
        (["jerkadm/PoleContact-v0@1.5"], "must be a number in [0, 1]"),
        (["jerkadm/PoleContact-v0@nan"], "must be a number in [0, 1]"),
        (["jerkadm/Mixed-v0@0.5"], "one task of jerkadm/Mixed-v0"),
    ],
)
def test_teachers_at_trade_offs_that_cannot_make_one_student_are_refused(tmp_path, keys, message):
    policies = {key: FixedPolicy(POLE_ACTION, env_kwargs=SHORT) for key in keys}
    with pytest.raises(DistillError, match=message.replace("[", r"\[").replace("]", r"\]")):
        distill(DistillConfig(teachers={}), str(tmp_path / "x"), verbose=False, policies=policies)
    assert not os.path.exists(tmp_path / "x")


def test_a_teacher_at_a_trade_off_it_was_not_trained_at_is_refused(tmp_path, tiny_run):
    cfg = DistillConfig(teachers={"jerkadm/PoleContact-v0@0.5": tiny_run})
    with pytest.raises(DistillError, match="trained at preference None, not at w = 0.5"):
        distill(cfg, str(tmp_path / "x"), verbose=False)
    assert not os.path.exists(tmp_path / "x")


class _SeenAt(FixedPolicy):
    """A constant teacher that says it was trained at the trade-off ``trained_preference`` and keeps
    every observation it is asked about."""

    def __init__(self, action, w: float) -> None:
        super().__init__(action, env_kwargs=SHORT)
        self.trained_preference = w
        self.obs_layout = observation_layout(preference=w)
        self.seen: list[np.ndarray] = []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.seen.append(np.array(obs))
        return super().predict(obs, state, episode_start, deterministic)


def test_a_teacher_trained_at_another_w_answers_a_key_only_when_retargeted(tmp_path):
    """``retarget: true`` lets ``ENV_ID@0.2`` take a tuner trained at 0.7: its episodes are at 0.2 (the
    env's reward and the student's observation), and the teacher is asked as at 0.7, its own w."""
    key = "jerkadm/PoleContact-v0@0.2"
    with pytest.raises(DistillError, match=r"trained at preference 0.7, not at w = 0.2 \(retarget: true"):
        distill(
            DistillConfig(teachers={}), str(tmp_path / "x"), verbose=False, policies={key: _SeenAt(POLE_ACTION, 0.7)}
        )
    teacher = _SeenAt(POLE_ACTION, 0.7)
    cfg = DistillConfig(teachers={}, iterations=1, episodes=2, epochs=1, retarget=True)
    out = distill(cfg, str(tmp_path / "student"), verbose=False, policies={key: teacher})
    assert len(teacher.seen) == 2 * 2 * 10 and all(obs[-1] == np.float32(0.7) for obs in teacher.seen)
    with open(os.path.join(out, DISTILL_RECORD)) as fh:
        record = json.load(fh)
    assert record["teachers"][key]["trained_at"] == 0.7 and record["draws"][key]["preference"] == 0.2
