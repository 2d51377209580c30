"""``reset_mask`` seen: sub-envs whose episodes end on different steps, reset alone.

The vector env's other tests run sub-envs whose episodes all end on the same step, so a
vector env that reset every sub-env whenever any one is reset would pass them. Here each
sub-env has its own episode length (``episode_seconds`` set per sub-env), so one ends while
the others are mid-episode. After ``reset(options={"reset_mask": mask})`` an unmasked sub-env
keeps its tick counter (``experiment.k``) and its last observation, and its next step is,
bit for bit, the next step of a single env seeded alike that was never reset. The same holds
through the SB3 adapter, which resets a finished sub-env alone in the step it ends. A last
test plays both checks against a vector env that ignores ``reset_mask`` and sees them fail.
"""

import gymnasium as gym
import numpy as np
import pytest

import jerkadm_env  # noqa: F401  (registers the ids)
from jerkadm_env.envs import JerkAdmittanceTuningVecEnv

ENV_ID = "jerkadm/PoleContact-v0"
#: 25 ticks of 2 ms: 0.05 s per env step, so that the episodes below are short.
TICKS_PER_STEP = 25
#: Each sub-env's episode length, s: 6, 10 and 14 env steps, ending on different steps.
EPISODE_SECONDS = (0.3, 0.5, 0.7)
#: Sub-env i is seeded SEED + i, as the vector env does with an int seed.
SEED = 5
#: Env steps played: sub-env 0's episode ends twice, sub-env 1's once, sub-env 2's once.
STEPS = 16
#: The step after which sub-env 1 alone is reset mid-episode (no episode has ended yet).
MID_EPISODE_RESET_STEP = 2


def _actions(n: int) -> np.ndarray:
    """STEPS random action batches (STEPS, n, 5), float32 as a policy gives them."""
    rng = np.random.default_rng(0)
    return rng.uniform(-1.0, 1.0, (STEPS, n, 5)).astype(np.float32)


def _singles(n: int) -> list:
    """n single envs, built and seeded as the vector env's sub-envs, with their episode lengths."""
    envs = []
    for i in range(n):
        env = gym.make(ENV_ID, ticks_per_step=TICKS_PER_STEP, disable_env_checker=True).unwrapped
        env.episode_seconds = EPISODE_SECONDS[i]
        envs.append(env)
    return envs


def _play_vector_env_with_masked_resets() -> dict[str, int]:
    """Step the vector env and single envs side by side; reset ended (and once, a mid-episode)
    sub-envs with ``reset_mask`` and check the others kept their episode. Returns counts of what
    was seen, for the caller to check that the episodes did end on different steps."""
    n = len(EPISODE_SECONDS)
    vec = JerkAdmittanceTuningVecEnv(
        n, scenario="pole_contact", responsiveness_weight=0.2, ticks_per_step=TICKS_PER_STEP
    )
    vec.set_attr("episode_seconds", list(EPISODE_SECONDS))
    singles = _singles(n)
    obs, _ = vec.reset(seed=SEED)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=SEED + i)[0])
    assert [e.max_episode_steps for e in vec.envs] == [6, 10, 14]
    seen = {"masked_resets": 0, "kept": 0}
    for t, a in enumerate(_actions(n)):
        obs, rew, term, trunc, _ = vec.step(a)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(a[i])
            np.testing.assert_array_equal(obs[i], o, err_msg=f"step {t}, sub-env {i}")
            np.testing.assert_array_equal(rew[i], r, err_msg=f"step {t}, sub-env {i}")
            assert (term[i], trunc[i]) == (te, tr), f"step {t}, sub-env {i}"
        mask = term | trunc
        if t == MID_EPISODE_RESET_STEP:
            assert not mask.any()
            mask = np.array([False, True, False])
        if not mask.any():
            continue
        assert not mask.all()  # the point of the test: some sub-envs are mid-episode
        ticks = [e.experiment.k for e in vec.envs]
        new_obs, _ = vec.reset(options={"reset_mask": mask})
        for i, env in enumerate(singles):
            if mask[i]:
                np.testing.assert_array_equal(new_obs[i], env.reset()[0], err_msg=f"step {t}, sub-env {i}")
                assert vec.envs[i].experiment.k == 0
                seen["masked_resets"] += 1
            else:
                assert vec.envs[i].experiment.k == ticks[i] == env.experiment.k > 0, f"step {t}, sub-env {i}"
                np.testing.assert_array_equal(new_obs[i], obs[i], err_msg=f"step {t}, sub-env {i}")
                seen["kept"] += 1
    vec.close()
    return seen


def _play_sb3_adapter() -> dict[str, int]:
    """Step the SB3 adapter (under VecMonitor, as ``jerkadm train`` builds it) and single envs side
    by side: a finished sub-env resets alone in the step it ends, the others go on as the singles."""
    from agents.training.sb3_adapter import make_sb3_vec_env

    n = len(EPISODE_SECONDS)
    venv = make_sb3_vec_env(ENV_ID, n, {"ticks_per_step": TICKS_PER_STEP})
    for i, seconds in enumerate(EPISODE_SECONDS):
        venv.set_attr("episode_seconds", seconds, indices=i)
    singles = _singles(n)
    venv.seed(SEED)
    obs = venv.reset()
    assert venv.get_attr("max_episode_steps") == [6, 10, 14]
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=SEED + i)[0])
    seen = {"ended": 0, "went_on": 0}
    for t, a in enumerate(_actions(n)):
        obs, rew, dones, infos = venv.step(a)
        assert not dones.all()
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(a[i])
            assert dones[i] == (te or tr), f"step {t}, sub-env {i}"
            np.testing.assert_array_equal(rew[i], np.float32(r), err_msg=f"step {t}, sub-env {i}")
            if dones[i]:
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (tr and not te)
                assert "episode" in infos[i]
                np.testing.assert_array_equal(obs[i], env.reset()[0], err_msg=f"step {t}, sub-env {i}")
                seen["ended"] += 1
            else:
                np.testing.assert_array_equal(obs[i], o, err_msg=f"step {t}, sub-env {i}")
                seen["went_on"] += 1
    assert [x.k for x in venv.get_attr("experiment")] == [e.experiment.k for e in singles]
    venv.close()
    return seen


def test_unmasked_sub_envs_keep_their_episode_and_continue_as_single_envs():
    seen = _play_vector_env_with_masked_resets()
    # sub-env 0 ends at steps 5 and 11, sub-env 1 (reset after step 2) at 12, sub-env 2 at 13
    assert seen["masked_resets"] == 5 and seen["kept"] == 10


def test_sb3_adapter_resets_a_finished_sub_env_alone_and_the_others_continue():
    seen = _play_sb3_adapter()
    assert seen["ended"] == 4  # sub-env 0 at steps 5 and 11, sub-env 1 at 9, sub-env 2 at 13
    assert seen["went_on"] == STEPS * len(EPISODE_SECONDS) - 4


@pytest.mark.parametrize("play", [_play_vector_env_with_masked_resets, _play_sb3_adapter])
def test_a_vector_env_that_ignores_reset_mask_fails_these_checks(monkeypatch, play):
    reset = JerkAdmittanceTuningVecEnv.reset

    def reset_all(self, *, seed=None, options=None):
        options = {k: v for k, v in (options or {}).items() if k != "reset_mask"}
        return reset(self, seed=seed, options=options or None)

    monkeypatch.setattr(JerkAdmittanceTuningVecEnv, "reset", reset_all)
    with pytest.raises(AssertionError, match=r"step \d+, sub-env \d"):
        play()
