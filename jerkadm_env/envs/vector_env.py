"""A native vector env: N simulated UR3e stepped in lockstep, without a Python loop per tick.

Each sub-env is a :class:`JerkAdmittanceTuningEnv` (its own MuJoCo model and
data, its own randomised episode). One vector step decodes the N actions in one
numpy pass, then ``num_threads`` threads each take their share of the robots
through the whole env step: a robot that resets, or whose window has a world
event or hand motion inside it, through the single env's Python step; all the
others in one compiled call (:func:`jerkadm_env.envs.measure.batch_window`:
each robot's window of control ticks, its measurement, observation, reward and
truncation, and the sub-env's clock and counters, holding no GIL); only a
window that stopped comes back to its sub-env's Python. So one thread's Python
runs beside the other's compiled windows; the threads join once per env step,
and the info is made as batch arrays. Transitions equal those of N single envs
seeded alike, bit for bit, whatever the threads' order.

Autoreset follows Gymnasium >= 1.1's default, NEXT_STEP: the step after a
sub-env's episode ended resets it (reward 0, not terminated, not
truncated) and ignores its action.

    envs = gym.make_vec("jerkadm/PoleContact-v0", num_envs=16, vectorization_mode="vector_entry_point")
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..control.layout import C_VV, N_COEFFS
from ..control.status import Status
from .codec import decode_batch
from .measure import (
    INFO_LIMITER,
    INFO_METRICS,
    INFO_PREFERENCE,
    INFO_STOP,
    INFO_TIME,
    METRIC_ROWS,
    N_INFO,
    batch_window,
    new_items,
    set_item,
)
from .tuning_env import OBS_CLIP, JerkAdmittanceTuningEnv

__all__ = ["JerkAdmittanceTuningVecEnv", "DEFAULT_THREADS"]

#: Threads stepping robots side by side (the machines this project runs on have 2 cores).
DEFAULT_THREADS = 2


#: The info keys of the window's metrics (:data:`.measure.METRIC_ROWS`, in order).
METRIC_INFO = tuple("reward_" + name if name in ("vibration", "responsiveness") else name for name in METRIC_ROWS)
#: The info keys of the limiter decided last (means over the joints), in the info's order.
LIMITER_INFO = ("J", "Jy", "Js", "P", "H")
#: The info keys that are not floats: each a column of its own in the step's info.
OTHER_INFO = ("contact", "status", "experiment", "termination_reason")
#: The row of each float info key in the step's block of float info (:data:`.measure.N_INFO` rows).
FLOAT_INFO_ROWS = {
    **{key: INFO_METRICS + i for i, key in enumerate(METRIC_INFO)},
    "reward_stop": INFO_STOP,
    "time": INFO_TIME,
    "preference": INFO_PREFERENCE,
    **{key: INFO_LIMITER + j for j, key in enumerate(LIMITER_INFO)},
}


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
        # the robots each thread takes through the step: i % num_threads == t
        self._thread_robots = [range(t, self.num_envs, self.num_threads) for t in range(self.num_threads)]
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._obs = np.zeros((self.num_envs, *(first.observation_space.shape or ())), dtype=np.float32)
        self._items: Any = None  # batch_window's items (a numba typed List), made at the first batch
        self._item_src: list[tuple | None] = [None] * self.num_envs  # the sub-env's entry each slot holds
        self._rngs: Any = None  # each sub-env's current-noise generator (a typed List), kept across its episodes
        self._rng_src: list[np.random.Generator | None] = [None] * self.num_envs
        self._names = np.array([env.experiment.cfg.name for env in self.envs], dtype=object)  # each one's experiment
        self._items_lock = threading.Lock()
        unbatched = set(first.info_keys) - set(FLOAT_INFO_ROWS) - set(OTHER_INFO)
        if unbatched:
            raise RuntimeError(f"the vector env has no batched info column for {sorted(unbatched)}")
        self._every = np.ones(self.num_envs, dtype=bool)  # the step info's masks: one array, read-only
        self._every.setflags(write=False)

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
        n_envs = self.num_envs
        obs = np.zeros_like(self._obs)
        rewards = np.zeros(n_envs)
        terminated = np.zeros(n_envs, dtype=bool)
        truncated = np.zeros(n_envs, dtype=bool)
        status = np.zeros(n_envs, dtype=np.int64)  # the info's status, contact and numbers, written where made
        contact = np.zeros(n_envs, dtype=bool)
        finfo = np.zeros((N_INFO, n_envs))
        rows: list[tuple | None] = [None] * n_envs  # each robot's info values, in its info_keys order
        autoreset = self._autoreset
        stepping = np.flatnonzero(~autoreset).tolist()
        decided, cols, coeff_rows, u = self._decide(actions, stepping)
        limits = None if cols is None else np.array([cols[key] for key in LIMITER_INFO])  # (5, B), by position
        position = [-1] * n_envs  # each robot's position in the decoding (-1: it resets)
        for p, i in enumerate(stepping):
            position[i] = p
        batches: list[_Batch | None] = [None] * self.num_threads

        def run(t: int) -> None:
            """Thread t's robots through the step.

            Those that reset, or whose window needs the separate calls, through their Python step;
            the rest in one compiled call, then their bookkeeping. The compiled call
            (:func:`.measure.batch_window`) holds no GIL, so one thread's Python runs beside the
            other's windows; the robots share no state (their entries of the shared items list
            change under a lock).
            """
            order = []
            for i in self._thread_robots[t]:
                p = position[i]
                env = self.envs[i]
                if p < 0:
                    obs[i], info = env.reset()
                    rows[i] = tuple(info.values())
                    continue
                plan = env.batch_begin(decided[p]) if coeff_rows is not None else None
                if plan is not None:
                    order.append((i, p, plan))
                    continue
                env.begin_step(actions[i], decided[p])
                obs[i], rewards[i], terminated[i], truncated[i], rows[i] = env.run_step(info_as_row=True)
            items = self._batch_items(order) if order else (None, None)
            outputs = (obs, rewards, truncated, status, contact, finfo)
            batch = batches[t] = _Batch(order, self.envs, items, coeff_rows, u, outputs, limits)
            batch.run()
            batch.finish(terminated, rows)

        if self._pool is None:
            run(0)
        else:
            for _ in self._pool.map(run, range(self.num_threads)):  # re-raises a thread's exception here
                pass
        info = self._batch_columns(rows, [b for b in batches if b is not None], cols, (status, contact, finfo))
        self._autoreset = terminated | truncated
        self._obs = obs
        return obs.copy(), rewards, terminated, truncated, info

    def _decide(
        self, actions: np.ndarray, indices: list[int]
    ) -> tuple[list[tuple], dict | None, np.ndarray | None, np.ndarray]:
        """(u, limiter, coefficient rows) of each listed robot's action, decoded in one numpy pass.

        The same numbers as each sub-env's own :func:`next_u` and :meth:`ActionCodec.decode_u`
        (row by row, whatever the robots decoded beside it). Also the batch's limiter columns
        ({J, Jy, Js, P, H}: (B,), None for the linear variant), its (B, 8, 1) coefficient rows
        (zeros for the linear variant; None for per-joint groups, whose robots take the separate calls)
        and its (B, size) parameters u in [0, 1] units.
        """
        if not indices:
            return [], None, None, np.zeros((0, *(self.single_action_space.shape or ())))
        envs = [self.envs[i] for i in indices]
        u = (np.clip(actions[indices], -1.0, 1.0) + 1.0) / 2.0
        rate = envs[0].max_param_rate
        if rate is not None:
            r = rate / 2.0  # in u units; the rate is given in action units
            prev = np.stack([e.u for e in envs])
            u = np.clip(u, prev - r, prev + r)
        if envs[0].variant == "linear":
            rows0 = np.zeros((len(envs), N_COEFFS - C_VV, 1))
            return [(u[b], None, None) for b in range(len(envs))], None, rows0, u
        joints = [e.experiment.cfg.joints for e in envs] if envs[0].per_joint else []  # for per-joint groups only
        decoded, cols, rows = decode_batch([e.codec for e in envs], u, joints, with_arrays=True)
        return [(u[b], lim, r) for b, (lim, r) in enumerate(decoded)], cols, rows, u

    def _batch_items(self, order: list[tuple]) -> tuple[Any, Any]:
        """:func:`.measure.batch_window`'s ``items`` and ``rngs`` (numba typed Lists), each listed robot's current.

        A robot's generator is the same object from episode to episode (reseeded in place), so its
        slot is set once. The threads share the lists (each its own robots' slots); a lock keeps
        their making and their changes one at a time.
        """
        with self._items_lock:
            for i, _, _ in order:
                env = self.envs[i]
                item = env.batch_item()
                if self._item_src[i] is item:
                    continue
                if self._items is None:
                    self._items = new_items(item, self.num_envs)  # every slot this item until its robot's own
                set_item(self._items, i, item)
                self._item_src[i] = item
                self._names[i] = env.experiment.cfg.name  # a new item: a new episode
                rng = env.experiment.estimator.rng
                if self._rng_src[i] is not rng:
                    if self._rngs is None:
                        self._rngs = new_items(rng, self.num_envs)
                    set_item(self._rngs, i, rng)
                    self._rng_src[i] = rng
            return self._items, self._rngs

    def _batch_columns(self, rows: list[tuple | None], batches: list[_Batch], cols: dict | None, made_arrays) -> dict:
        """Gymnasium's vector info: the robots' info rows and the batches' results as one array per key.

        ``rows``: the info values (:attr:`JerkAdmittanceTuningEnv.info_keys` order) of the robots that
        made them; ``made_arrays``: the step's (status, contact, float info block) that the batches'
        call wrote for its robots, with the values :meth:`JerkAdmittanceTuningEnv.finish_window`
        gives; the float keys are rows of the block. Each key's mask is all True.
        """
        status, contact, finfo = made_arrays
        keys = self.envs[0].info_keys
        made = [i for i in range(self.num_envs) if rows[i] is not None]
        if any(len(rows[i]) != len(keys) for i in made):  # type: ignore[arg-type]
            raise RuntimeError("the sub-envs' infos do not share their keys")
        for batch in batches if cols is None else ():  # per-joint limiters: their means (the batch wrote the rest)
            fast = batch.fast
            if not len(fast):
                continue
            robots = batch.robots[fast]
            means = np.array([self.envs[i].limiter_means() for i in robots.tolist()])
            finfo[INFO_LIMITER : INFO_LIMITER + len(LIMITER_INFO), robots] = means.T
        arrays = {
            "contact": contact,
            "status": status,
            "experiment": self._names.copy(),
            "termination_reason": np.full(self.num_envs, "", dtype=object),
        }
        out: dict[str, Any] = {}
        for j, key in enumerate(keys):
            row = FLOAT_INFO_ROWS.get(key)
            arr = finfo[row] if row is not None else arrays[key]  # every key has its column (checked at init)
            for i in made:
                arr[i] = rows[i][j]  # type: ignore[index]
            out[key] = arr
            out["_" + key] = self._every  # every sub-env has every key here
        return out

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


#: The status code of a window that ended without a stop.
_OK = int(Status.OK)


class _Batch:
    """The robots of one vector step that :func:`.measure.batch_window` steps: their plans in, results out.

    ``order``: (sub-env, position in the step's decoding, plan) of each (one thread's robots);
    ``items``: batch_window's (items, rngs); ``coeff_rows``, ``u`` and ``limits``: the decoding's
    coefficient rows, parameters and limiter (J, J_y, J_s, P, H: (5, B); None for per-joint groups),
    by position; ``outputs``: the step's arrays that the call writes at its robots' rows
    (observations, rewards, truncated, the info's status, contact and float block).
    """

    def __init__(self, order: list[tuple], envs: list, items: tuple, coeff_rows, u, outputs: tuple, limits) -> None:
        m = len(order)
        self.order, self.envs, self.outputs = order, envs, outputs
        self.items, self.rngs = items
        self.fast = np.arange(m)  # all of them until finish finds a stopped one
        self.stopped = 0
        if not m:
            return
        robots, positions, plans = zip(*order, strict=True)
        self.robots = np.array(robots, dtype=np.int64)
        self.positions = np.array(positions, dtype=np.intp)
        table = np.array(plans, dtype=np.int64).reshape(m, 3)
        self.k0, self.n, self.switch = (np.ascontiguousarray(table[:, j]) for j in range(3))
        self.rows = coeff_rows[self.positions]
        if limits is not None:  # the info's limiter, written before the call (the arrays are warm here)
            finfo = outputs[-1]
            finfo[INFO_LIMITER : INFO_LIMITER + len(LIMITER_INFO), self.robots] = limits[:, self.positions]
        self.u = u[self.positions]
        self.ran = np.zeros(m, dtype=np.int64)
        self.measured = np.zeros(m, dtype=bool)
        self.switched = np.zeros(m, dtype=bool)

    def run(self) -> None:
        """The robots' windows, in one compiled call that holds no GIL."""
        if self.order:
            obs, rewards, truncated, status, contact, finfo = self.outputs
            self.stopped = batch_window(
                self.items, self.rngs, self.robots, self.k0, self.n, self.switch, self.rows, self.u, OBS_CLIP,
                obs, rewards, truncated, status, contact, finfo, self.ran, self.measured, self.switched,
            )  # fmt: skip

    def finish(self, terminated: np.ndarray, rows: list) -> None:
        """The robots whose window stopped; ``fast``: the positions whose info the arrays give.

        A robot that stopped gets its result from :meth:`JerkAdmittanceTuningEnv.batch_stop` (its
        row in ``rows``); the call wrote the others' (reward, truncation, observation, info and the
        sub-env's own bookkeeping).
        """
        if not self.stopped:  # the call counted them: nothing to touch after it, where none stopped
            return
        obs, rewards, truncated, status = self.outputs[:4]
        stopped = status[self.robots] != _OK
        for b in np.flatnonzero(stopped).tolist():
            i = self.order[b][0]
            _, rewards[i], terminated[i], truncated[i], rows[i] = self.envs[i].batch_stop(
                int(self.ran[b]), int(status[i]), bool(self.switched[b]), bool(self.measured[b]), obs[i]
            )
        self.fast = np.flatnonzero(~stopped)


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
