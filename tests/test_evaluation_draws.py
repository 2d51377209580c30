"""An evaluation plays every policy on the same episodes, whatever draws a tuner was trained on.

A run trained with ``jerkadm train --plant-config`` (or a config's ``randomization``) records the
draws it was trained on in its env kwargs. Those choose the episodes, not what the policy sees: if
they went with the tuner alone, the tuner and the baselines would play different robots under the
same seed, and every paired difference would compare nothing. Here a run "trained" on a 10 Hz servo
is played beside Table 1 on one seed: by default both meet the robot of that seed's standard draws;
asked for the run's own draws (the CLI's default), both meet the 10 Hz servo.
"""

from __future__ import annotations

import shutil

import pytest
import yaml

from agents.evaluation.evaluate import _run_kwargs, run_episode
from agents.evaluation.policies import Table1
from agents.training.runs import load_run
from jerkadm_env.envs import VALIDATION_SEEDS

SLOW_SERVO_HZ = 10.0  # outside the standard draws (15-40 Hz)
ENV_ID = "jerkadm/PoleContact-v0"


def _run_trained_on_a_slow_servo(tiny_run, tmp_path) -> str:
    run = tmp_path / "slow_servo_run"
    shutil.copytree(tiny_run, run)
    cfg_path = run / "config.yaml"
    cfg = yaml.safe_load(cfg_path.read_text())
    cfg["env_kwargs"] = {**(cfg.get("env_kwargs") or {}), "randomization": {"servo_bandwidth": [SLOW_SERVO_HZ] * 2}}
    cfg_path.write_text(yaml.safe_dump(cfg))
    return str(run)


def _servo_hz(episode) -> float:
    return float(episode.trace.config.servo_bandwidth)


def test_a_tuner_and_the_baselines_meet_the_same_robot(tiny_run, tmp_path):
    tuner = load_run(_run_trained_on_a_slow_servo(tiny_run, tmp_path))
    assert "randomization" not in tuner.env_kwargs  # it is no requirement of the model's
    assert tuner.trained_draws["randomization"]["servo_bandwidth"] == [SLOW_SERVO_HZ] * 2
    seed = VALIDATION_SEEDS[0]
    mine = run_episode(tuner, ENV_ID, seed, keep_trace=True)
    table1 = run_episode(Table1(), ENV_ID, seed, keep_trace=True)
    assert _servo_hz(mine) == _servo_hz(table1)  # one robot for both
    assert _servo_hz(mine) >= 15.0  # the standard draws' (15-40 Hz)
    assert mine.trace.config == table1.trace.config  # the whole episode's draws, not only the servo


def test_the_runs_own_draws_go_to_every_policy_when_asked(tiny_run, tmp_path):
    tuner = load_run(_run_trained_on_a_slow_servo(tiny_run, tmp_path))
    kwargs = _run_kwargs([tuner])  # what `jerkadm evaluate --run` plays by default
    assert kwargs["randomization"]["servo_bandwidth"] == [SLOW_SERVO_HZ] * 2
    seed = VALIDATION_SEEDS[0]
    mine = run_episode(tuner, ENV_ID, seed, env_kwargs=kwargs, keep_trace=True)
    table1 = run_episode(Table1(), ENV_ID, seed, env_kwargs=kwargs, keep_trace=True)
    assert _servo_hz(mine) == _servo_hz(table1) == pytest.approx(SLOW_SERVO_HZ, rel=1e-12)  # drawn log-uniformly
