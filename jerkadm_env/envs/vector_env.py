"""A native vector env: N simulated UR3e stepped in lockstep, without a Python loop per tick.

Each sub-env is a :class:`JerkAdmittanceTuningEnv` (its own MuJoCo model and
data, its own randomised episode); one vector step applies the N actions,
then runs every robot's whole window of control ticks, its measurement and its
observation as one compiled call (:func:`jerkadm_env.envs.measure.env_window`,
which holds no GIL; a window with a world event inside it runs as separate calls) on
``num_threads`` threads, each thread taking its share of the robots through
the whole env step (autoreset, decoding, window, measurement, observation and
reward), so one robot's Python runs beside another's compiled window; the
threads join once per env step. Transitions equal those of N single envs seeded
alike, whatever the threads' order.

Autoreset follows Gymnasium >= 1.1's default, NEXT_STEP: the step after a
sub-env's episode ended resets it (reward 0, not terminated, not
truncated) and ignores its action.

    envs = gym.make_vec("jerkadm/PoleContact-v0", num_envs=16, vectorization_mode="vector_entry_point")
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .codec import decode_batch
from .tuning_env import JerkAdmittanceTuningEnv

__all__ = ["JerkAdmittanceTuningVecEnv", "DEFAULT_THREADS"]

#: Threads stepping robots side by side (the machines this project runs on have 2 cores).
DEFAULT_THREADS = 2


class JerkAdmittanceTuningVecEnv(VectorEnv):
    """N :class:`JerkAdmittanceTuningEnv` robots in lockstep.

    Args:
        num_envs: N >= 1.
        num_threads: threads running the robots' windows (1: none).
        render_mode: passed to the sub-envs (``render()`` returns a tuple of frames).
        **kwargs: any keyword of :class:`JerkAdmittanceTuningEnv` (the same for every sub-env).

    Observations (N, obs_dim) float32; rewards (N,) float64; ``terminated``
    and ``truncated`` (N,) bool; ``info``: each key of the single env's info
    as an array of N with its ``_key`` mask (Gymnasium's vector convention),
    plus ``final_obs``/``final_info`` are not used (NEXT_STEP mode).

    Raises:
        ValueError: ``num_envs < 1``; in :meth:`step`, an action batch of the
            wrong shape or with NaN/inf in any row (before any sub-env steps).
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self, num_envs: int = 1, *, num_threads: int = DEFAULT_THREADS, render_mode: str | None = None, **kwargs: Any
    ) -> None:
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if int(num_threads) != num_threads or num_threads < 1:
            raise ValueError(f"num_threads must be an integer >= 1, got {num_threads!r}")
        self.num_envs = int(num_envs)
        self.envs = [JerkAdmittanceTuningEnv(render_mode=render_mode, **kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": first.metadata["render_fps"]}
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        self.num_threads = min(int(num_threads), self.num_envs)
        self._pool = ThreadPoolExecutor(self.num_threads) if self.num_threads > 1 else None
        self._chunks = [list(range(self.num_envs))[t :: self.num_threads] for t in range(self.num_threads)]
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._obs = np.zeros((self.num_envs, *(first.observation_space.shape or ())), dtype=np.float32)

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every sub-env, or those of ``options["reset_mask"]``.

        ``reset_mask``: bool (N,); the others keep their episode and their last observation.
        ``seed``: an int (sub-env i gets seed + i), a list of N, or None.
        """
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"reset_mask must have shape ({self.num_envs},), got {mask.shape}")
        else:
            mask = np.ones(self.num_envs, dtype=bool)
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must list {self.num_envs} seeds, got {len(seeds)}")
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(mask):
            self._obs[i], infos[i] = self.envs[i].reset(seed=seeds[i], options=options or None)
        self._autoreset[mask] = False
        return self._obs.copy(), self._batch_infos(infos)

    def step(self, actions):
        """Step every sub-env with its row of ``actions`` (N, action_dim).

        Sub-envs whose episode ended at the previous step are reset instead and ignore their
        action (NEXT_STEP autoreset: reward 0, not terminated, not truncated). The others take
        their actions (decoded in one pass), run their windows and measurements on the threads,
        and build their results.

        Returns:
            (observations (N, obs_dim) float32, rewards (N,), terminated (N,) bool, truncated (N,)
            bool, infos in Gymnasium's vector form).

        Raises:
            ValueError: ``actions`` of the wrong shape or with NaN/inf in any row (nothing is applied).
        """
        actions = np.asarray(actions, dtype=np.float64)
        expected = (self.num_envs,) + self.single_action_space.shape
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected}, got {actions.shape}")
        if not np.all(np.isfinite(actions)):
            bad = np.flatnonzero(~np.all(np.isfinite(actions.reshape(self.num_envs, -1)), axis=1))
            raise ValueError(f"actions must be finite; rows {bad.tolist()} hold NaN or inf (nothing was applied)")
        obs = np.zeros_like(self._obs)
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        rows: list[tuple] = [()] * self.num_envs  # each robot's info values, in its info_keys order
        autoreset = self._autoreset

        def run(chunk: list[int]) -> None:
            """The chunk's robots through the whole step, each writing its own rows.

            Each robot's Python (reset, begin_step, finish_window) runs on the thread beside the
            other threads' compiled windows, which hold no GIL; the robots share no state.
            """
            stepping = []
            for i in chunk:
                if autoreset[i]:
                    obs[i], info = self.envs[i].reset()
                    rows[i] = tuple(info.values())
                else:
                    stepping.append(i)
            for i, decided in zip(stepping, self._decide(actions, stepping), strict=True):
                env = self.envs[i]
                env.begin_step(actions[i], decided)
                obs[i], rewards[i], terminated[i], truncated[i], rows[i] = env.run_step(info_as_row=True)

        if self._pool is None:
            run(list(range(self.num_envs)))
        else:
            for _ in self._pool.map(run, self._chunks):  # re-raises a thread's exception here
                pass
        self._autoreset = terminated | truncated
        self._obs = obs
        return obs.copy(), rewards, terminated, truncated, self._batch_rows(rows)

    def _decide(self, actions: np.ndarray, indices: list[int]) -> list[tuple[np.ndarray, Any, Any]]:
        """(u, limiter, coefficient rows) of each listed robot's action, decoded in one numpy pass.

        The same numbers as each sub-env's own :func:`next_u` and :meth:`ActionCodec.decode_u`
        (row by row, whatever the robots decoded beside it).
        """
        if not indices:
            return []
        envs = [self.envs[i] for i in indices]
        u = (np.clip(actions[indices], -1.0, 1.0) + 1.0) / 2.0
        rate = envs[0].max_param_rate
        if rate is not None:
            r = rate / 2.0  # in u units; the rate is given in action units
            prev = np.stack([e.u for e in envs])
            u = np.clip(u, prev - r, prev + r)
        if envs[0].variant == "linear":
            return [(u[b], None, None) for b in range(len(envs))]
        decoded = decode_batch([e.codec for e in envs], u, [e.experiment.cfg.joints for e in envs])
        return [(u[b], lim, rows) for b, (lim, rows) in enumerate(decoded)]

    def _batch_rows(self, rows: list[tuple]) -> dict[str, Any]:
        """Gymnasium's vector info from each robot's info values (:attr:`JerkAdmittanceTuningEnv.info_keys` order).

        The arrays :meth:`_batch_infos` makes of the same infos, without a dict per robot.
        """
        keys = [env.info_keys for env in self.envs]
        if any(k != keys[0] or len(r) != len(k) for k, r in zip(keys, rows, strict=True)):
            return self._batch_infos([dict(zip(k, r, strict=True)) for k, r in zip(keys, rows, strict=True)])
        return _full_batch(keys[0], zip(*rows, strict=True))

    def _batch_infos(self, infos: list[dict]) -> dict[str, Any]:
        """Gymnasium's vector info: each key as an array of N, with a ``_key`` mask."""
        out: dict[str, Any] = {}
        first = infos[0]
        if first and all(info.keys() == first.keys() for info in infos):  # every key in every info
            return _full_batch(first, ([info[key] for info in infos] for key in first))
        keys = dict.fromkeys(k for info in infos for k in info)
        for key in keys:
            present = np.array([key in info for info in infos])
            values = [info.get(key) for info in infos]
            sample = next((v for v in values if v is not None), None)
            if isinstance(sample, (bool, np.bool_)):
                arr = np.array([bool(v) if v is not None else False for v in values])
            elif isinstance(sample, (int, np.integer)) and not isinstance(sample, bool):
                arr = np.array([int(v) if v is not None else 0 for v in values])
            elif isinstance(sample, (float, np.floating)):
                arr = np.array([float(v) if v is not None else 0.0 for v in values])
            else:
                arr = np.array(values, dtype=object)
            out[key] = arr
            out["_" + key] = present
        return out

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Call a method of (or read an attribute of) every sub-env."""
        results = []
        for env in self.envs:
            attr = getattr(env, name)
            results.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(results)

    def get_attr(self, name: str) -> tuple:
        """An attribute of every sub-env."""
        return tuple(getattr(env, name) for env in self.envs)

    def set_attr(self, name: str, values) -> None:
        """Set an attribute on every sub-env (one value, or a list of N)."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"values must have length {self.num_envs}, got {len(values)}")
        for env, value in zip(self.envs, values, strict=True):
            setattr(env, name, value)

    def render(self):
        """The sub-envs' frames (rgb_array), as a tuple."""
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        """Close every sub-env and shut the thread pool down (waiting for its threads)."""
        for env in self.envs:
            env.close()
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


def _full_batch(keys, columns) -> dict[str, Any]:
    """Gymnasium's vector info where every sub-env has every key: each key's column as an array, mask all True.

    Numbers (bool, int, float) become a numeric array, anything else an object array.
    """
    out: dict[str, Any] = {}
    for key, column in zip(keys, columns, strict=True):
        if isinstance(column[0], (bool, int, float, np.bool_, np.integer, np.floating)):
            out[key] = np.array(column)
        else:
            out[key] = np.array(column, dtype=object)
        out["_" + key] = np.ones(len(column), dtype=bool)
    return out
