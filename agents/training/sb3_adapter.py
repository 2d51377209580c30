"""stable-baselines3 on the native vector env: a thin ``VecEnv`` adapter.

:class:`SB3VecEnv` gives SB3 a ``VecEnv`` over any Gymnasium ``VectorEnv``
in NEXT_STEP autoreset mode, in particular
:class:`jerkadm_env.envs.JerkAdmittanceTuningVecEnv` (one process, N robots).
It turns Gymnasium's next-step autoreset into SB3's same-step reset: a
sub-env whose episode ended is reset at once (``reset_mask``), the step
returns its first observation, and ``infos[i]["terminal_observation"]``
holds the last one; ``TimeLimit.truncated`` marks truncations for
bootstrapping. Seeding (``seed()``, then the next ``reset``),
``env_method``, ``get_attr``/``set_attr``, VecNormalize, VecMonitor and
EvalCallback work as with SB3's own vector envs.

    venv = make_sb3_vec_env("jerkadm/PoleContact-v0", n_envs=16)
"""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

__all__ = ["SB3VecEnv", "make_sb3_vec_env", "MONITOR_KEYS"]

#: Info keys VecMonitor copies into each finished episode's record.
MONITOR_KEYS = ("reward_vibration", "reward_responsiveness", "termination_reason")


class SB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` (NEXT_STEP autoreset, with ``reset_mask``)."""

    def __init__(self, venv: gym.vector.VectorEnv) -> None:
        mode = venv.metadata.get("autoreset_mode")
        if mode is not None and mode != gym.vector.AutoresetMode.NEXT_STEP:
            raise ValueError(f"SB3VecEnv needs a NEXT_STEP vector env, got {mode}")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._obs: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        """Reset every sub-env and return the observations.

        The seeds are those of ``seed()``, the options those of ``set_options()`` (the first sub-env's, for
        all); both are used once (cleared after this reset).
        """
        seeds = [None if s is None else int(s) for s in self._seeds]
        # VectorEnv.reset declares seed: int | None; its sub-classes (Sync, Async, the native one) take a list
        obs, _ = cast(Any, self.venv).reset(
            seed=seeds if any(s is not None for s in seeds) else None, options=self._options[0] or None
        )
        self._reset_seeds()
        self._reset_options()
        self._obs = obs
        return obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the (N, action_dim) actions for :meth:`step_wait`."""
        self._actions = np.asarray(actions)

    def step_wait(self):
        """Step every sub-env with the kept actions; a sub-env whose episode ended is reset at once.

        Returns:
            (obs, rewards, dones, infos): the observations (a reset sub-env's first one), float32 rewards,
            terminated or truncated, and one info dict per sub-env (``terminal_observation`` and
            ``TimeLimit.truncated`` where its episode ended).
        """
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        infos = self._split_infos(info)
        done = terminated | truncated
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if done.any():
            new_obs, _ = self.venv.reset(options={"reset_mask": done})
            obs = np.where(done[:, None], new_obs, obs)
        self._obs = obs
        return obs.copy(), rewards.astype(np.float32), done, infos

    def _split_infos(self, info: dict[str, Any]) -> list[dict[str, Any]]:
        """Gymnasium's vector info (each key an array of N, with its ``_key`` mask) as N dicts.

        Numpy scalars become Python ones; a sub-env's dict holds the keys its mask marks, in the info's order.
        """
        keys = [key for key in info if not key.startswith("_")]
        columns = [_python_items(info[key]) for key in keys]
        masks = [info.get("_" + key) for key in keys]
        if keys and all(mask is None or np.all(mask) for mask in masks):  # every dict holds every key
            return [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key, items, mask in zip(keys, columns, masks, strict=True):
            for i in range(self.num_envs) if mask is None else np.flatnonzero(mask):
                out[i][key] = items[i]
        return out

    def close(self) -> None:
        """Close the wrapped vector env."""
        self.venv.close()

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The attribute ``attr_name`` of the sub-envs at ``indices`` (default: all)."""
        values = cast(Any, self.venv).get_attr(attr_name)  # VectorEnv declares none; its sub-classes have one
        return [values[i] for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set the attribute ``attr_name`` to ``value`` on the sub-envs at ``indices`` (default: all)."""
        venv = cast(Any, self.venv)  # VectorEnv declares no get_attr/set_attr; its sub-classes have them
        current = list(venv.get_attr(attr_name))
        for i in self._indices(indices):
            current[i] = value
        venv.set_attr(attr_name, current)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """Call ``method_name`` of the sub-envs at ``indices`` (default: all); return what each returns."""
        subs = cast(Any, self.venv.unwrapped).envs  # the sub-envs themselves (VectorEnv declares no envs)
        return [getattr(subs[i], method_name)(*method_args, **method_kwargs) for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        """Whether the sub-envs at ``indices`` are wrapped in ``wrapper_class``: False for each."""
        return [False for _ in self._indices(indices)]

    def get_images(self):
        """The sub-envs' frames (the wrapped env's ``render()``), as a list."""
        return list(self.venv.render())


def _python_items(values) -> list[Any]:
    """The N entries of one vector info key, each numpy scalar as its Python scalar (``.item()``).

    A 1-D numeric array converts in one ``tolist()`` call (the same Python values as ``.item()`` of
    each entry, without N numpy scalars made first); an object array or a sequence entry by entry;
    the rows of a 2-D array stay arrays.
    """
    if isinstance(values, np.ndarray) and values.ndim == 1 and values.dtype != object:
        return values.tolist()
    return [value.item() if isinstance(value, np.generic) else value for value in values]


def make_sb3_vec_env(
    env_id: str, n_envs: int, env_kwargs: dict | None = None, *, monitor: bool = True, num_threads: int | None = None
) -> VecEnv:
    """One process, ``n_envs`` robots: the native vector env of ``env_id`` under SB3 (and VecMonitor)."""
    import jerkadm_env  # noqa: F401  (registers the ids)

    kwargs = dict(env_kwargs or {})
    if num_threads is not None:
        kwargs["num_threads"] = num_threads
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    adapter = SB3VecEnv(venv)
    return VecMonitor(adapter, info_keywords=MONITOR_KEYS) if monitor else adapter
