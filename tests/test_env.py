"""The tuning environment: spaces, mapping, reward, checkers, vector envs."""

from __future__ import annotations

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jerkadm_env  # noqa: F401  (registers the ids)
from jerkadm_env.control.admittance import LimiterParams, check_condition_28
from jerkadm_env.envs import ENV_IDS, EVAL_SEEDS, TRAIN_SEED_LIMIT, JerkAdmittanceTuningEnv
from jerkadm_env.envs.tuning_env import J_MAX, J_MIN

T = 0.002
TABLE1 = LimiterParams.table1()
CN = TABLE1.replace(Jy=TABLE1.J)  # the paper's cN: J_y = J makes J(a) = [-J, J]


def make(env_id="jerkadm/PoleContact-v0", **kw):
    return gym.make(env_id, disable_env_checker=True, **kw)


def episode(env_id, limiter, seed=0, **kw):
    env = make(env_id, **kw)
    env.reset(seed=seed)
    action = env.unwrapped.params_to_action(limiter)
    steps = []
    while True:
        _, r, term, trunc, info = env.step(action)
        steps.append((r, info))
        if term or trunc:
            break
    env.close()
    return steps


def total(steps, key=None):
    return sum(r if key is None else info[key] for r, info in steps)


# ---------------------------------------------------------------- spaces and mapping
def test_spaces_dt_model_and_render_fps():
    env = make().unwrapped
    assert env.action_space.shape == (5,) and env.action_space.dtype == np.float32
    assert env.observation_space.dtype == np.float32
    assert env.dt == pytest.approx(50 * T)
    assert env.metadata["render_fps"] == round(1 / env.dt)
    assert env.model.opt.timestep <= 0.0005
    pj = JerkAdmittanceTuningEnv("circle6d", per_joint=True, ticks_per_step=25)
    assert pj.action_space.shape == (30,) and pj.dt == pytest.approx(0.05)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5))
def test_every_action_is_a_valid_limiter_and_round_trips(a):
    env = _ENV
    action = np.asarray(a, dtype=np.float32)
    lim = env.action_to_params(action)
    check_condition_28(lim, T)  # raises if (28) fails
    assert float(lim.Jy) <= float(lim.J) and J_MIN * (1 - 1e-9) <= float(lim.J) <= J_MAX * (1 + 1e-9)
    np.testing.assert_allclose(env.params_to_action(lim), action, atol=2e-5)


_ENV = JerkAdmittanceTuningEnv("pole_contact")


def test_box_corners_are_valid():
    for corner in np.array(np.meshgrid(*[[-1.0, 1.0]] * 5)).T.reshape(-1, 5):
        check_condition_28(_ENV.action_to_params(corner), T)


def test_baselines_lie_inside_the_ranges_and_cN_is_expressible():
    for lim in (TABLE1, CN, TABLE1.replace(J=J_MIN, Jy=J_MIN, P=5.0 / J_MIN)):
        back = _ENV.action_to_params(_ENV.params_to_action(lim))
        for field in ("J", "Jy", "Js", "P", "H"):
            assert float(getattr(back, field)) == pytest.approx(float(getattr(lim, field)), rel=1e-4)
    assert _ENV.params_to_action(CN)[1] == pytest.approx(1.0)  # u = 1: J_y = J exactly
    assert float(_ENV.action_to_params(_ENV.params_to_action(CN)).Jy) == float(
        _ENV.action_to_params(_ENV.params_to_action(CN)).J
    )


def test_out_of_range_params_and_bad_actions():
    with pytest.raises(ValueError, match="outside the action ranges"):
        _ENV.params_to_action(TABLE1.replace(J=1e5, Jy=10.0))
    for bad in ([np.nan, 0, 0, 0, 0], [0, 0, np.inf, 0, 0]):
        with pytest.raises(ValueError, match="finite"):
            _ENV.action_to_params(np.asarray(bad, dtype=np.float32))
    big = np.array([3.0, -7.0, 0.5, 1.5, -1.0])
    assert _ENV.action_to_params(big).as_dict().keys() == TABLE1.as_dict().keys()
    clipped = _ENV.action_to_params(np.clip(big, -1, 1))
    for k, v in _ENV.action_to_params(big).as_dict().items():
        assert float(v) == float(clipped.as_dict()[k])
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan] * 5, dtype=np.float32))


def test_max_param_rate_limits_each_step():
    env = make(max_param_rate=0.1).unwrapped
    env.reset(seed=0)
    start = env.params_to_action(TABLE1)
    _, _, _, _, info = env.step(np.ones(5, dtype=np.float32))
    now = env.params_to_action(env.limiter)
    assert np.all(now - start <= 0.1 + 1e-5) and np.any(now - start > 0.099)


# ---------------------------------------------------------------- reward
def test_total_is_the_weighted_sum_of_the_terms():
    env = make(vibration_weight=2.0, responsiveness_weight=0.3)
    env.reset(seed=4)
    a = env.unwrapped.params_to_action(TABLE1)
    for _ in range(25):
        _, r, term, trunc, info = env.step(a)
        assert r == pytest.approx(
            2.0 * info["reward_vibration"] + 0.3 * info["reward_responsiveness"] + info["reward_stop"]
        )
        if term or trunc:
            break


def test_reward_is_deterministic_for_a_seed_and_seeds_differ():
    a = [r for r, _ in episode("jerkadm/PoleContact-v0", TABLE1, seed=11)]
    b = [r for r, _ in episode("jerkadm/PoleContact-v0", TABLE1, seed=11)]
    c = [r for r, _ in episode("jerkadm/PoleContact-v0", TABLE1, seed=12)]
    assert a == b and a != c


def test_contact_table1_cP_scores_better_than_cN():
    p = episode("jerkadm/PoleContact-v0", TABLE1, randomize=False)
    s = episode("jerkadm/PoleContact-v0", CN, randomize=False)
    assert total(p) > total(s)
    assert total(p, "reward_vibration") > total(s, "reward_vibration")


def test_contact_plain_admittance_scores_worst_on_vibration():
    lin = total(episode("jerkadm/PoleContact-v0", TABLE1, randomize=False, variant="linear"), "reward_vibration")
    for lim in (TABLE1, CN):
        assert lin < total(episode("jerkadm/PoleContact-v0", lim, randomize=False), "reward_vibration")


def test_hand_guiding_over_limited_is_less_responsive_and_stopping_does_not_pay():
    over = episode("jerkadm/HandGuide-v0", TABLE1.replace(J=J_MIN, Jy=J_MIN, P=5.0 / J_MIN), randomize=False)
    ref = episode("jerkadm/HandGuide-v0", TABLE1, randomize=False)
    per_step = lambda steps: total(steps, "reward_responsiveness") / len(steps)  # noqa: E731
    assert per_step(over) < per_step(ref)
    # over-limiting makes the robot lag the hand until joint 0's torque limit stops it
    assert over[-1][1]["termination_reason"].startswith("protective stop")
    assert total(over) < total(ref)  # the stop penalty covers the steps it cut off


def test_same_info_keys_every_step():
    env = make("jerkadm/Mixed-v0")
    _, info0 = env.reset(seed=3)
    keys = set(info0)
    for _ in range(5):
        _, _, _, _, info = env.step(env.action_space.sample())
        assert set(info) == keys
    assert {"reward_vibration", "reward_responsiveness", "reward_stop", "termination_reason"} <= keys


def test_divergence_ends_the_episode_with_a_reason():
    env = make()
    env.reset(seed=0)
    exp = env.unwrapped._exp
    exp.plant.data.qpos[0] = np.nan  # a diverged simulation
    _, r, term, trunc, info = env.step(env.action_space.sample())
    assert term and not trunc and "diverged" in info["termination_reason"]
    assert info["reward_stop"] < 0


def test_reset_is_deterministic():
    env = make("jerkadm/Mixed-v0")
    o1, _ = env.reset(seed=123)
    s1 = [env.step(np.zeros(5, np.float32))[0] for _ in range(3)]
    o2, _ = env.reset(seed=123)
    s2 = [env.step(np.zeros(5, np.float32))[0] for _ in range(3)]
    np.testing.assert_array_equal(o1, o2)
    for a, b in zip(s1, s2, strict=True):
        np.testing.assert_array_equal(a, b)


def test_eval_seeds_are_held_out():
    assert min(EVAL_SEEDS) >= TRAIN_SEED_LIMIT


# ---------------------------------------------------------------- checkers and clients
@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_gymnasium_env_checker(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_sb3_env_checker(env_id):
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)
        check_env(gym.make(env_id), warn=True)


def test_make_vec_async():
    envs = gym.make_vec("jerkadm/PoleContact-v0", num_envs=2, vectorization_mode="async")
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2,) + envs.single_observation_space.shape
        obs, r, term, trunc, info = envs.step(envs.action_space.sample())
        assert r.shape == (2,) and np.all(np.isfinite(r))
    finally:
        envs.close()


def _gl_available() -> bool:
    if os.environ.get("MUJOCO_GL") not in ("egl", "osmesa", "glfw"):
        return False
    try:
        import mujoco

        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()
        return True
    except Exception:
        return False


@pytest.mark.skipif(not _gl_available(), reason="no OpenGL backend (set MUJOCO_GL=egl or osmesa)")
def test_rgb_array_render():
    env = make(render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    env.close()


def test_rl_zoo3_trains_on_the_env(tmp_path):
    pytest.importorskip("rl_zoo3")
    import subprocess
    import sys

    conf = os.path.join(os.path.dirname(__file__), "..", "configs", "rl_zoo3_ppo.yml")
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        "jerkadm/PoleContact-v0",
        "--gym-packages",
        "jerkadm_env",
        "-conf",
        conf,
        "-n",
        "512",
        "--log-folder",
        str(tmp_path),
        "--seed",
        "0",
        "--eval-freq",
        "-1",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    runs = list(tmp_path.glob("ppo/jerkadm-PoleContact-v0_*"))
    assert runs and (runs[0] / "jerkadm-PoleContact-v0.zip").exists()
    header = (runs[0] / "1.monitor.csv").read_text().splitlines()[1]
    assert "reward_vibration" in header  # the info keys reach the Monitor


def test_stop_penalty_covers_exactly_the_steps_cut_off():
    env = gym.make("jerkadm/HandGuide-v0", randomize=False)
    env.reset(seed=0)
    action = env.unwrapped.params_to_action(LimiterParams.table1().replace(J=30.0, Jy=30.0, P=5.0 / 30.0))
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(action)
        steps += 1
        if term or trunc:
            break
    assert term
    assert info["reward_stop"] == pytest.approx(-5.0 * (1 + 90 - steps))  # this step and the 90 - steps after it


def test_overrides_of_V_and_A_reach_the_limiter():
    env = gym.make("jerkadm/PoleContact-v0", overrides={"A": 2.0, "V": 0.5}).unwrapped
    env.reset(seed=0)
    assert float(env.limiter.A) == 2.0 and float(env.limiter.V) == 0.5
    assert float(env._exp.controller.limiter.A) == 2.0
    with pytest.raises(ValueError, match="too large"):
        gym.make("jerkadm/PoleContact-v0", overrides={"A": 20.0})
