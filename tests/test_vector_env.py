"""The native vector env against N single envs, seed for seed; its bad input; SB3 on it."""

import gymnasium as gym
import numpy as np
import pytest

import jerkadm_env  # noqa: F401
from jerkadm_env.control.status import Status
from jerkadm_env.envs import JerkAdmittanceTuningEnv, JerkAdmittanceTuningVecEnv

#: A hand that drives cP into joint 0's torque limit about 2.5 s into Experiment I (README).
STOPPING_HAND = {"push_stiffness": 1500.0, "push_damping": 20.0}


def _play_both(kwargs, seeds, steps, actions):
    n = len(seeds)
    vec = JerkAdmittanceTuningVecEnv(n, **kwargs)
    singles = [JerkAdmittanceTuningEnv(**kwargs) for _ in range(n)]
    obs, _ = vec.reset(seed=list(seeds))
    ref_obs = np.stack([e.reset(seed=s)[0] for e, s in zip(singles, seeds, strict=True)])
    np.testing.assert_array_equal(obs, ref_obs)
    done = np.zeros(n, dtype=bool)
    seen = {"stop": 0, "autoreset": 0}
    for t in range(steps):
        a = actions(t)
        obs, rew, term, trunc, info = vec.step(a)
        for i, env in enumerate(singles):
            if done[i]:  # NEXT_STEP: this step resets sub-env i and ignores its action
                o, inf = env.reset()
                r, te, tr = 0.0, False, False
                seen["autoreset"] += 1
            else:
                o, r, te, tr, inf = env.step(a[i])
            np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-9)
            assert rew[i] == pytest.approx(r, rel=1e-9, abs=1e-12)
            assert (term[i], trunc[i]) == (te, tr)
            # every key of the single env's info, in Gymnasium's vector form (the value and its mask)
            assert sorted(k for k in info if not k.startswith("_")) == sorted(inf)
            for key, value in inf.items():
                assert info["_" + key][i] and info[key][i] == value, key
                assert type(info[key][i].item() if isinstance(info[key][i], np.generic) else info[key][i]) is type(
                    value
                )
            seen["stop"] += inf["status"] == Status.PROTECTIVE_STOP
        done = term | trunc
    vec.close()
    return seen


def test_vector_env_equals_single_envs_with_random_actions():
    rng = np.random.default_rng(0)
    acts = [rng.uniform(-1, 1, (3, 5)).astype(np.float32) for _ in range(45)]
    seen = _play_both({"scenario": "pole_contact"}, [5, 6, 7], 45, lambda t: acts[t])
    assert seen["autoreset"] == 3  # every sub-env ended its 40-step episode and was reset


def test_vector_env_equals_single_envs_through_a_protective_stop_and_autoreset():
    table1 = JerkAdmittanceTuningEnv("hand_guide").params_to_action(
        jerkadm_env.control.admittance.LimiterParams.table1()
    )
    kwargs = {"scenario": "hand_guide", "randomize": False, "overrides": STOPPING_HAND}
    seen = _play_both(kwargs, [0, 1], 30, lambda t: np.stack([table1, table1]))
    assert seen["stop"] == 2 and seen["autoreset"] == 2


def test_make_vec_returns_the_native_env_and_passes_checks():
    env = gym.make_vec("jerkadm/PoleContact-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(env.unwrapped, JerkAdmittanceTuningVecEnv)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


def test_vector_env_bad_input_is_rejected_before_anything_steps():
    with pytest.raises(ValueError, match="num_envs"):
        JerkAdmittanceTuningVecEnv(0)
    vec = JerkAdmittanceTuningVecEnv(2, scenario="pole_contact", num_threads=1)
    vec.reset(seed=0)
    times = [e._exp.k for e in vec.envs]
    with pytest.raises(ValueError, match=r"shape \(2, 5\)"):
        vec.step(np.zeros((3, 5)))
    bad = np.zeros((2, 5))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"rows \[1\]"):
        vec.step(bad)
    assert [e._exp.k for e in vec.envs] == times  # nothing half applied
    vec.close()


def test_sb3_trains_on_the_native_vector_env_and_resets_same_step():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.training.sb3_adapter import make_sb3_vec_env

    venv = make_sb3_vec_env("jerkadm/PoleContact-v0", 2, {"ticks_per_step": 100})
    venv.seed(3)
    obs = venv.reset()
    assert obs.shape == (2, venv.observation_space.shape[0])
    finals = 0
    for _ in range(20):  # 20 steps of 0.2 s: each 4 s episode ends once
        obs, _, dones, infos = venv.step(np.zeros((2, 5), dtype=np.float32))
        for i in np.flatnonzero(dones):
            finals += 1
            assert "terminal_observation" in infos[i] and "episode" in infos[i]
            assert not np.array_equal(infos[i]["terminal_observation"], obs[i])  # the new episode's first obs
    assert finals == 2
    assert venv.get_attr("ticks_per_step") == [100, 100]
    model = PPO("MlpPolicy", VecNormalize(venv), n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    assert model.num_timesteps >= 64


def test_a_diverging_sub_env_ends_its_episode_with_a_reason_and_its_sibling_goes_on():
    vec = JerkAdmittanceTuningVecEnv(2, scenario="pole_contact", num_threads=2)
    single = JerkAdmittanceTuningEnv("pole_contact")
    vec.reset(seed=[3, 4])
    single.reset(seed=3)
    model = vec.envs[1]._exp.plant.model  # sub-env 1's velocity loop turned into huge positive feedback
    model.actuator_gainprm[6:12, 0] *= -1e6
    model.actuator_biasprm[6:12, 2] *= -1e6
    for t in range(3):
        obs, rew, term, trunc, info = vec.step(np.zeros((2, 5)))
        o, r, te, tr, _ = single.step(np.zeros(5))
        np.testing.assert_array_equal(obs[0], o)  # the sibling is untouched
        assert rew[0] == r and not term[0]
        assert np.all(np.isfinite(obs)) and np.isfinite(rew).all()
        if t == 0:
            assert term[1] and info["status"][1] == Status.DIVERGED
            assert "diverged" in info["termination_reason"][1]
        if t == 1:  # NEXT_STEP autoreset of the diverged sub-env
            assert not term[1] and rew[1] == 0.0
    vec.close()


def _same_bits(a, b) -> bool:
    """a and b are the same float64 bit for bit (-0.0 is not 0.0; NaN equals the same NaN)."""
    return np.float64(a).tobytes() == np.float64(b).tobytes()


def _exactly_equal_steps(vec_out, singles_out):
    """The vector step's results equal the single envs' bit for bit (observations, rewards, ends, info)."""
    obs, rew, term, trunc, info = vec_out
    for i, (o, r, te, tr, inf) in enumerate(singles_out):
        np.testing.assert_array_equal(obs[i].view(np.uint32), o.view(np.uint32))
        assert _same_bits(rew[i], r) and (term[i], trunc[i]) == (te, tr)
        assert sorted(k for k in info if not k.startswith("_")) == sorted(inf)
        for key, value in inf.items():
            got = info[key][i]
            assert info["_" + key][i] and (_same_bits(got, value) if isinstance(value, float) else got == value), key
            assert type(got.item() if isinstance(got, np.generic) else got) is type(value), key


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scenario": "mixed"},
        {"scenario": "pole_contact", "preference": "random", "max_param_rate": 0.5},
        {"scenario": "pole_contact", "observe_plant": True},
        {"scenario": "pole_contact", "variant": "linear"},
        # the episode's last window (35 ticks) ends before the decision's tick (40): no switch in it
        {"scenario": "pole_contact", "episode_seconds": 0.97, "decision_delay": 40},
    ],
)
def test_the_batched_windows_equal_single_envs_bit_for_bit(monkeypatch, kwargs):
    """Robots whose windows have no world event or hand motion run in one compiled call per thread.

    Every sub-env still equals a single env seeded alike, bit for bit, across episodes and
    autoresets; and the batch took every one of the pole's windows, an episode's first (which
    starts with the task's event at tick 0) included, so the equality is of that path.
    """
    from jerkadm_env.envs import vector_env

    stepped = []
    batch = vector_env.batch_window

    def counted(items, rngs, robots, *a):
        stepped.extend(vec.envs[i].experiment.cfg.name == "exp2" for i in robots)
        return batch(items, rngs, robots, *a)

    monkeypatch.setattr(vector_env, "batch_window", counted)
    n, steps = 4, 70
    vec = JerkAdmittanceTuningVecEnv(n, num_threads=2, **kwargs)
    singles = [JerkAdmittanceTuningEnv(**kwargs) for _ in range(n)]
    seeds = [21, 22, 23, 24]
    obs, _ = vec.reset(seed=seeds)
    np.testing.assert_array_equal(obs, np.stack([e.reset(seed=s)[0] for e, s in zip(singles, seeds, strict=True)]))
    rng = np.random.default_rng(5)
    done = np.zeros(n, dtype=bool)
    pole_steps = 0
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n, 5))
        pole_steps += sum(e.experiment.cfg.name == "exp2" for e, d in zip(singles, done, strict=True) if not d)
        out = vec.step(a)
        ref = []
        for i, env in enumerate(singles):
            if done[i]:
                o, inf = env.reset()
                ref.append((o, 0.0, False, False, inf))
            else:
                ref.append(env.step(a[i]))
        _exactly_equal_steps(out, ref)
        done = out[2] | out[3]
        for sub, env in zip(vec.envs, singles, strict=True):  # the limiters made on first read: the same
            assert type(sub.limiter) is type(env.limiter)
            assert type(sub.experiment.controller.limiter) is type(env.experiment.controller.limiter)
            _same_bookkeeping(sub, env)
    vec.close()
    assert sum(stepped) == pole_steps > 0


def _count_batch_stops(monkeypatch, vec) -> list[int]:
    """The sub-envs (their index in ``vec``) whose batched windows stop, in order, as they stop."""
    stopped: list[int] = []
    original = JerkAdmittanceTuningEnv.batch_stop

    def batch_stop(self, *args):
        stopped.append(vec.envs.index(self))
        return original(self, *args)

    monkeypatch.setattr(JerkAdmittanceTuningEnv, "batch_stop", batch_stop)
    return stopped


def _same_bookkeeping(sub, env):
    """The sub-env's clock, controller tally and limiters are the single env's."""
    exp, ref = sub.experiment, env.experiment
    assert (exp.k, exp.controller.steps, exp.controller.empty_set_count) == (
        ref.k,
        ref.controller.steps,
        ref.controller.empty_set_count,
    )
    for lim, ref_lim in ((sub.limiter, env.limiter), (exp.controller.limiter, ref.controller.limiter)):
        for key, value in ref_lim.as_dict().items():
            np.testing.assert_array_equal(getattr(lim, key), value)


@pytest.mark.parametrize("decision_delay", [0, 45])
def test_a_sub_env_that_diverges_inside_a_batched_window_ends_as_a_single_env_does(monkeypatch, decision_delay):
    """A divergence in a batched window ends the episode with the single env's reward and reason.

    With the decision applied at the window's first tick (0) the new limiter is in force when the
    window diverges; 45 ticks in, it diverges before the switch: the controller keeps the limiter in
    force before, as the single env's does.
    """
    kwargs = {"scenario": "pole_contact", "decision_delay": decision_delay}
    vec = JerkAdmittanceTuningVecEnv(2, num_threads=2, **kwargs)
    stopped = _count_batch_stops(monkeypatch, vec)
    single = JerkAdmittanceTuningEnv(**kwargs)
    vec.reset(seed=[3, 4])
    single.reset(seed=4)
    rng = np.random.default_rng(1)
    for t in range(6):
        if t == 3:  # sub-env 1's velocity loop turned into huge positive feedback, in both
            for model in (vec.envs[1]._exp.plant.model, single._exp.plant.model):
                model.actuator_gainprm[6:12, 0] *= -1e6
                model.actuator_biasprm[6:12, 2] *= -1e6
        a = rng.uniform(-1, 1, (2, 5))
        out = vec.step(a)
        ref = single.step(a[1])
        _same_bookkeeping(vec.envs[1], single)
        np.testing.assert_array_equal(out[0][1], ref[0])
        assert out[1][1] == ref[1] and (out[2][1], out[3][1]) == ref[2:4]
        for key, value in ref[4].items():
            assert out[4][key][1] == value, key
        if ref[2]:
            assert out[4]["status"][1] == Status.DIVERGED and t == 3
            assert stopped == [1]  # the batched window's stop, through batch_stop
            assert "diverged" in out[4]["termination_reason"][1] and out[1][1] < -5.0
            break
    else:
        raise AssertionError("the sub-env did not diverge")
    vec.close()


def test_new_reward_weights_reach_the_batched_windows_from_the_next_step():
    """set_reward_weights between steps: the compiled windows' rewards use the new weights, as single envs do."""
    n = 2
    vec = JerkAdmittanceTuningVecEnv(n, scenario="pole_contact", num_threads=2)
    singles = [JerkAdmittanceTuningEnv("pole_contact") for _ in range(n)]
    vec.reset(seed=[8, 9])
    for env, seed in zip(singles, [8, 9], strict=True):
        env.reset(seed=seed)
    rng = np.random.default_rng(2)
    for t in range(6):
        if t == 3:
            vec.call("set_reward_weights", 0.2, 0.8)
            for env in singles:
                env.set_reward_weights(0.2, 0.8)
        a = rng.uniform(-1, 1, (n, 5))
        rewards = vec.step(a)[1]
        ref = [env.step(a[i])[1] for i, env in enumerate(singles)]
        np.testing.assert_array_equal(rewards, ref)
    assert vec.envs[0].reward_weights == {"vibration": 0.2, "responsiveness": 0.8}
    vec.envs[0].reward_weights["vibration"] = 5.0  # a copy: nothing changes
    assert vec.envs[0].reward_weights["vibration"] == 0.2
    with pytest.raises(ValueError, match="exactly the keys"):
        vec.envs[0].reward_weights = {"vibration": 1.0}
    vec.close()


#: Joint 0's torque limit (Nm) that the pole's contact reaches (the UR3e's is 54 Nm): protective stops.
WEAK_SHOULDER = {"plant_kwargs": {"torque_limits": [6.0, 54.0, 28.0, 9.0, 9.0, 9.0]}}


@pytest.mark.parametrize("decision_delay", [20, 49])
def test_protective_stops_inside_batched_windows_equal_single_envs(monkeypatch, decision_delay):
    """A torque-limit stop in the middle of a batched window: the stop's step counted, the reward, the
    info and the controller's state and limiter as the single env's, then the autoreset."""
    kwargs = {"scenario": "pole_contact", "overrides": WEAK_SHOULDER, "decision_delay": decision_delay}
    n, seeds = 3, [0, 1, 2]
    vec = JerkAdmittanceTuningVecEnv(n, num_threads=2, **kwargs)
    stopped = _count_batch_stops(monkeypatch, vec)
    singles = [JerkAdmittanceTuningEnv(**kwargs) for _ in range(n)]
    vec.reset(seed=seeds)
    for env, seed in zip(singles, seeds, strict=True):
        env.reset(seed=seed)
    rng = np.random.default_rng(3)
    done = np.zeros(n, dtype=bool)
    for _ in range(30):
        a = rng.uniform(-1, 1, (n, 5))
        out = vec.step(a)
        ref = []
        for i, env in enumerate(singles):
            if done[i]:  # NEXT_STEP: this step resets it
                o, inf = env.reset()
                ref.append((o, 0.0, False, False, inf))
            else:
                ref.append(env.step(a[i]))
        _exactly_equal_steps(out, ref)
        for sub, env in zip(vec.envs, singles, strict=True):
            _same_bookkeeping(sub, env)
            assert sub.experiment.loop.stop_reason == env.experiment.loop.stop_reason
        done = out[2] | out[3]
    vec.close()
    assert len(stopped) >= 2  # stops inside batched windows happened
