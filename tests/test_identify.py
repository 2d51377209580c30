"""From the robot to the tuner: identify the servo and friction, centre training on them, fine-tune a tuner."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
import yaml

from agents import cli
from agents.common.errors import USAGE_EXIT
from agents.deploy.identify import identify, load_plant_config, read_plant_config, sim_plant, write_plant_config
from jerkadm_env.envs import JerkAdmittanceTuningEnv
from jerkadm_env.robots.sim import plant as robot

#: The simulated robot to recover: a servo slower than the model's, more Coulomb and less viscous friction.
SET = {"servo_bandwidth": 14.0, "coulomb_scale": 1.4, "viscous_scale": 0.6}
SIM_DEADTIME, SIM_NOISE = 0.006, 0.02  # s, A
#: What "recovered" means beside the reported uncertainty (relative error).
TOLERANCE = 0.15
#: The tiny training runs' PPO: two rollouts of 16 env steps on 2 envs.
TINY = """\
algo: ppo
env_id: jerkadm/PoleContact-v0
n_envs: 2
total_timesteps: 32
policy_kwargs: {net_arch: [16, 16]}
algo_kwargs: {n_steps: 8, batch_size: 16, n_epochs: 1}
eval_freq: 0
progress_bar: false
"""


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """identify on a simulated UR3e whose servo and friction were set (SET); the written plant config."""
    doc = identify(sim_plant(SIM_DEADTIME, SIM_NOISE, seed=5, **SET))
    path = str(tmp_path_factory.mktemp("plant") / "plant.json")
    return doc, write_plant_config(path, doc)


@pytest.mark.parametrize("field", sorted(SET))
def test_identify_recovers_the_servo_and_friction_set_on_the_simulated_plant(identified, field):
    doc, _ = identified
    value, sigma = doc["env_kwargs"]["overrides"][field], doc["uncertainty"][field]
    assert sigma > 0
    assert abs(value - SET[field]) <= 2.0 * sigma, (field, value, sigma)
    if field != "viscous_scale":  # the viscous torque is ~0.1 Nm over the moves: 2 sigma is its bound
        assert value == pytest.approx(SET[field], rel=TOLERANCE)


def test_identify_ends_at_rest_where_it_started_and_the_env_takes_the_new_file(identified):
    doc, path = identified
    assert doc["version"] == 2
    m = doc["measured"]
    assert m["friction"]["joint"] == m["servo"]["joint"] == 0
    # every move is undone: the moves are about the start pose, not a drift away from it
    assert max(abs(v) for v in m["friction"]["speeds_rad_s"]) < 0.2
    env = JerkAdmittanceTuningEnv("pole_contact", **read_plant_config(path))
    env.reset(seed=0)
    assert env._exp.cfg.servo_bandwidth == pytest.approx(doc["env_kwargs"]["overrides"]["servo_bandwidth"])


def test_deploy_sim_and_reproduce_take_the_new_plant_config(identified, tmp_path, monkeypatch):
    from agents.cli import build_parser, deploy
    from jerkadm_env.paper import reproduce
    from jerkadm_env.robots.rtde.plant import VirtualClock

    doc, path = identified
    log = tmp_path / "run.npz"
    args = build_parser().parse_args(
        ["deploy", "--sim", "--params", "table1", "--duration", "0.1", "--plant-config", path, "--log", str(log)]
    )
    assert deploy.run(args, clock=VirtualClock()) == 0
    seen = {}

    class Seen(Exception):
        pass

    def experiment(name, variant, seed=0, **overrides):
        seen.update(overrides)
        raise Seen

    monkeypatch.setattr(reproduce, "measure_fig6", lambda deadtime: {})
    monkeypatch.setattr(reproduce, "_plot_fig6", lambda *a: None)
    monkeypatch.setattr(reproduce, "run_experiment", experiment)
    with pytest.raises(Seen):
        cli.main(["reproduce", "--plant-config", path, "--out", str(tmp_path / "out")])
    assert seen["servo_bandwidth"] == doc["env_kwargs"]["overrides"]["servo_bandwidth"]


def test_a_version_1_plant_config_is_still_read_and_a_newer_one_refused(tmp_path, capsys):
    v1 = write_plant_config(
        str(tmp_path / "v1.json"),
        {"version": 1, "env_kwargs": {"deadtime": 0.008, "overrides": {"current_noise_std": 0.03}}},
    )
    assert read_plant_config(v1) == {"deadtime": 0.008, "overrides": {"current_noise_std": 0.03}}
    v9 = write_plant_config(str(tmp_path / "v9.json"), {"version": 9, "env_kwargs": {"deadtime": 0.008}})
    code = cli.main(["reproduce", "--plant-config", v9, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == USAGE_EXIT and "plant config version 9" in err and len(err.strip().splitlines()) == 1


def test_sim_flags_must_be_positive(capsys, tmp_path):
    code = cli.main(["identify", "--sim", "--sim-servo-bandwidth", "-3", "--out", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert code == USAGE_EXIT and "--sim-servo-bandwidth must be a finite number > 0" in err


# ------------------------------------------------------------------ train --plant-config
def _tiny(tmp_path, extra: str = "") -> str:
    path = tmp_path / f"tiny{len(os.listdir(tmp_path))}.yaml"
    path.write_text(TINY + extra)
    return str(path)


def _run_config(run: str) -> dict:
    with open(os.path.join(run, "config.yaml")) as fh:
        return yaml.safe_load(fh)


def test_train_plant_config_centres_the_draws_on_the_identified_robot(identified, tmp_path):
    doc, path = identified
    runs = str(tmp_path / "runs")
    assert (
        cli.main(["train", "--config", _tiny(tmp_path), "--plant-config", path, "--runs-dir", runs, "--name", "a"]) == 0
    )
    cfg = _run_config(os.path.join(runs, "a"))
    ranges = cfg["env_kwargs"]["randomization"]
    for field in SET:
        value, sigma = doc["env_kwargs"]["overrides"][field], doc["uncertainty"][field]
        lo, hi = ranges[field]
        assert lo < value < hi and hi - lo == pytest.approx(4.0 * sigma, rel=1e-6)
    lo, hi = ranges["deadtime"]  # the simulated plant's 6 ms lies in the range of the one measured on the 2 ms grid
    assert lo <= SIM_DEADTIME <= hi and hi - lo < 0.002
    assert cfg["plant_config"]["sha256"] and cfg["plant_config"]["uncertainty"] == doc["uncertainty"]
    # the env draws inside those ranges, and differently per episode
    env = JerkAdmittanceTuningEnv("pole_contact", **cfg["env_kwargs"])
    drawn = []
    for seed in range(4):
        env.reset(seed=seed)
        drawn.append(env._exp.cfg.servo_bandwidth)
    lo, hi = ranges["servo_bandwidth"]
    assert all(lo <= b <= hi for b in drawn) and len(set(drawn)) == len(drawn)


def test_train_plant_config_refuses_a_mixture_of_draws(identified, tmp_path, capsys):
    """A mixture's components would replace the robot's ranges in their episodes: refused by name, nothing made."""
    _, path = identified
    runs = tmp_path / "runs"
    mix = "env_kwargs:\n  randomization_mix: [{weight: 1, randomization: {servo_bandwidth: [10, 18]}}]\n"
    code = cli.main(["train", "--config", _tiny(tmp_path, mix), "--plant-config", path, "--runs-dir", str(runs)])
    assert code == USAGE_EXIT and "randomization_mix" in capsys.readouterr().err
    assert not runs.exists()


def test_train_plant_config_of_version_1_pins_its_values(tmp_path):
    path = write_plant_config(
        str(tmp_path / "v1.json"), {"env_kwargs": {"deadtime": 0.008, "overrides": {"gravity_scale": 0.97}}}
    )
    runs = str(tmp_path / "runs")
    assert (
        cli.main(["train", "--config", _tiny(tmp_path), "--plant-config", path, "--runs-dir", runs, "--name", "v1"])
        == 0
    )
    kwargs = _run_config(os.path.join(runs, "v1"))["env_kwargs"]
    assert kwargs["deadtime"] == 0.008 and kwargs["overrides"] == {"gravity_scale": 0.97}
    assert "randomization" not in kwargs


# ------------------------------------------------------------------ train --init-from
@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    """A tiny trained tuner."""
    tmp = tmp_path_factory.mktemp("base")
    runs = str(tmp / "runs")
    assert cli.main(["train", "--config", _tiny(tmp), "--runs-dir", runs, "--name", "base"]) == 0
    return os.path.join(runs, "base")


def _weights(run: str) -> dict[str, np.ndarray]:
    from agents.evaluation.evaluate import load_run

    return {k: v.numpy().copy() for k, v in load_run(run).model.policy.state_dict().items()}


def test_init_from_starts_from_the_tuners_weights_and_statistics(base_run, tmp_path):
    """With a learning rate of 0 nothing is learnt: the fine-tuned run holds the weights it started from."""
    from agents.evaluation.evaluate import load_run

    runs = str(tmp_path / "runs")
    frozen = str(tmp_path / "frozen.yaml")
    with open(frozen, "w") as fh:
        fh.write(TINY.replace("n_epochs: 1}", "n_epochs: 1, learning_rate: 0.0}"))
    assert cli.main(["train", "--config", frozen, "--init-from", base_run, "--runs-dir", runs, "--name", "ft"]) == 0
    before, after = _weights(base_run), _weights(os.path.join(runs, "ft"))
    assert before.keys() == after.keys() and all(np.array_equal(before[k], after[k]) for k in before)
    # the statistics went on from the base run's: its observations counted again by as many of this run's
    base_count = load_run(base_run).obs_normalizer.obs_rms.count
    assert load_run(os.path.join(runs, "ft")).obs_normalizer.obs_rms.count == pytest.approx(2 * base_count, abs=1e-3)
    assert _run_config(os.path.join(runs, "ft"))["init_from"] == base_run
    # a run from scratch with the same config does not hold those weights
    assert cli.main(["train", "--config", frozen, "--runs-dir", runs, "--name", "scratch", "--seed", "1"]) == 0
    scratch = _weights(os.path.join(runs, "scratch"))
    assert not all(np.array_equal(before[k], scratch[k]) for k in before)


@pytest.mark.parametrize(
    "extra, fragment",
    [
        ("env_kwargs: {per_joint: true}\n", "observation layout differs"),
        ("normalize: false\n", "VecNormalize"),
        ("env_kwargs: {decision_delay: 7}\n", "ticks differs from the config's 7"),
    ],
)
def test_init_from_refuses_a_tuner_trained_for_another_contract(base_run, tmp_path, capsys, extra, fragment):
    code = cli.main(["train", "--config", _tiny(tmp_path, extra), "--init-from", base_run, "--runs-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == USAGE_EXIT and fragment in err and len(err.strip().splitlines()) == 1, err


def test_init_from_refuses_another_algo(base_run, tmp_path, capsys):
    sac = (
        "algo: sac\nenv_id: jerkadm/PoleContact-v0\nn_envs: 1\ntotal_timesteps: 8\neval_freq: 0\nprogress_bar: false\n"
    )
    path = tmp_path / "sac.yaml"
    path.write_text(sac)
    code = cli.main(["train", "--config", str(path), "--init-from", base_run, "--runs-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == USAGE_EXIT and "algo 'ppo' differs from the config's 'sac'" in err


def test_init_from_a_shipped_model_checks_its_hashes_before_unpickling(base_run, tmp_path, capsys):
    import shutil

    from agents.training.integrity import write_manifest

    shipped = str(tmp_path / "models" / "tiny")
    shutil.copytree(base_run, shipped)
    write_manifest(shipped)
    runs = str(tmp_path / "runs")
    assert (
        cli.main(["train", "--config", _tiny(tmp_path), "--init-from", shipped, "--runs-dir", runs, "--name", "ok"])
        == 0
    )
    with open(os.path.join(shipped, "model.zip"), "ab") as fh:
        fh.write(b"tampered")
    code = cli.main(["train", "--config", _tiny(tmp_path), "--init-from", shipped, "--runs-dir", runs, "--name", "no"])
    err = capsys.readouterr().err
    assert code == USAGE_EXIT and "does not match the recorded" in err and "model.zip" in err
    assert not os.path.exists(os.path.join(runs, "no", "model.zip"))


def test_plant_config_records_are_json_round_trips(identified):
    """What train records is the file as read (JSON numbers, lists)."""
    _, path = identified
    with open(path) as fh:
        assert json.load(fh) == load_plant_config(path)
    assert math.isfinite(robot.UR3E_COULOMB_FRICTION[0])
