"""Train a tuning policy with stable-baselines3 from a YAML config.

    jerkadm train --config configs/ppo_pole.yaml [--name NAME] [--total-timesteps N]

A config (all keys optional except ``env_id``; unknown keys are an error)::

    algo: ppo                   # ppo | sac
    env_id: jerkadm/PoleContact-v0
    env_kwargs: {}              # passed to gym.make
    n_envs: 2                   # robots trained on side by side
    vec_env: native             # native: one process, the batched JerkAdmittanceTuningVecEnv;
                                # subproc: one process per env (SubprocVecEnv)
    total_timesteps: 20000
    seed: 0                     # training seeds lie below TRAIN_SEED_LIMIT
    policy: MlpPolicy
    policy_kwargs: {net_arch: [64, 64]}
    algo_kwargs: {n_steps: 256} # any keyword of the SB3 algorithm
    normalize: true             # VecNormalize (observations and rewards)
    eval_freq: 2000             # env steps between evaluations (0: none)
    n_eval_episodes: 5          # the same first episodes of VALIDATION_SEEDS at every evaluation
    checkpoint_freq: 0          # env steps between checkpoints (0: only on Ctrl-C)
    progress_bar: true
    runs_dir: runs
    init_from: null             # models/<name> or runs/NAME: fine-tune its weights (and VecNormalize statistics)
    init_action: null           # a BestFixed JSON (jerkadm tune-fixed): the new policy's mean action starts there
    constraint: null            # {cost: responsiveness, limit: 0.2}: keep the deployed tuner's mean cost
                                # <= limit, minimise the other (PPO, a run at one preference w;
                                # agents.training.constraint)

``jerkadm train --plant-config plant.json`` (from ``jerkadm identify``) centres
the env's draws on the identified robot: each value +- 2 standard errors goes
into ``env_kwargs.randomization`` (:func:`agents.training.plant_config.plant_randomization`),
and the plant config is recorded in the run's ``config.yaml`` (key
``plant_config``). ``--init-from DIR`` starts from a trained tuner (a shipped one
is checked against its ``SHA256SUMS``); one whose observation layout, algo or
decision delay differ from the config's is refused by name.

Each run writes ``runs/<name>/``: ``model.zip``, ``vecnormalize.pkl`` (when
normalising), ``config.yaml`` (the resolved config), ``git_commit.txt``,
``evaluations.npz`` (EvalCallback history), ``checkpoints/`` and
``tensorboard/``. With ``eval_freq``, ``best/`` holds the policy whose mean return on
the validation episodes was the highest so far, as a run directory of its own
(config, model, VecNormalize statistics, ``selection.json``): model selection on
VALIDATION_SEEDS, never on the EVAL seeds.

    jerkadm train --resume runs/NAME [--total-timesteps N]

continues a run from ``checkpoints/latest.json``: the model, the VecNormalize statistics, the
timestep count, the SAC replay buffer, the evaluation history and the TensorBoard step. A
checkpoint is written every ``checkpoint_freq`` env steps (between rollouts) and on Ctrl-C;
writes are atomic (write, then rename), so a kill mid-write leaves the previous one intact.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from typing import TYPE_CHECKING, Any, cast

import yaml

from ..common.provenance import git_commit
from .config import (  # noqa: F401  (re-exported: the config's public names)
    ALGOS,
    INTERRUPTED_EXIT,
    OBS_LAYOUT_KEY,
    RUN_CONFIG,
    RUN_GIT_COMMIT,
    RUN_MODEL,
    RUN_VECNORMALIZE,
    TORCH_THREADS,
    VEC_ENVS,
    TrainConfig,
    algorithm_class,
    load_config,
    policy_kwargs,
    run_obs_layout,
)
from .constraint import constraint_callback, load_reference

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

__all__ = ["TrainConfig", "load_config", "train", "resume", "make_env_fn", "write_checkpoint", "latest_checkpoint"]


def make_env_fn(env_id: str, env_kwargs: dict, seed: int, rank: int, eval_seeds=None, monitor: bool = True):
    """A thunk for SB3 vector envs: an env seeded with seed + rank.

    It is Monitor-wrapped unless ``monitor`` is False (a VecMonitor over the vector env records the
    episodes instead).
    """

    def _thunk():
        import gymnasium as gym
        from stable_baselines3.common.monitor import Monitor

        import jerkadm_env  # noqa: F401  (registers the ids in subprocesses)
        from jerkadm_env.envs import SeedSequenceReset

        from .sb3_adapter import MONITOR_KEYS

        env = gym.make(env_id, **env_kwargs)
        if monitor:
            env = Monitor(env, info_keywords=MONITOR_KEYS)
        if eval_seeds is not None:
            env = SeedSequenceReset(env, eval_seeds)
        if eval_seeds is None:
            env.reset(seed=seed + rank)  # an evaluation env's first reset is its first seed
        env.action_space.seed(seed + rank)
        return env

    return _thunk


def make_train_env(cfg: TrainConfig, seed: int | None = None):
    """The training VecEnv: the native batched env in this process (default), or one process per env.

    Sub-env i is seeded with seed + i either way (default seed: cfg.seed).
    """
    seed = cfg.seed if seed is None else seed
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if cfg.vec_env == "native":
        from .sb3_adapter import make_sb3_vec_env

        venv = make_sb3_vec_env(cfg.env_id, cfg.n_envs, cfg.env_kwargs)
        venv.seed(seed)
        return venv
    fns = [make_env_fn(cfg.env_id, cfg.env_kwargs, seed, i) for i in range(cfg.n_envs)]
    return SubprocVecEnv(fns) if cfg.n_envs > 1 else DummyVecEnv(fns)


def train(cfg: TrainConfig, verbose: int = 1, resume: bool = False) -> str:
    """Train per ``cfg``; return the run directory.

    With ``resume`` the run continues from the last checkpoint in its directory (see
    :func:`write_checkpoint`): model, VecNormalize statistics, timestep count, SAC replay
    buffer, evaluation history and TensorBoard step. Ctrl-C writes a checkpoint, then raises
    KeyboardInterrupt.

    Raises:
        FileNotFoundError: ``resume`` and the run has no checkpoint.
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor, VecNormalize

    from jerkadm_env.envs import VALIDATION_SEEDS

    from .sb3_adapter import MONITOR_KEYS

    name = cfg.name or f"{cfg.algo}_{cfg.env_id.split('/')[-1]}_s{cfg.seed}_{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir = os.path.join(cfg.runs_dir, name)
    ckpt = latest_checkpoint(run_dir) if resume else None
    if resume and ckpt is None:
        raise FileNotFoundError(f"{run_dir}: no checkpoint to resume from ({CHECKPOINT_POINTER} missing)")
    state = _read_json(os.path.join(ckpt, CHECKPOINT_STATE)) if ckpt else {}
    init = load_init(cfg) if cfg.init_from and not ckpt else None  # refused before the run directory is made
    start_action = read_init_action(cfg) if cfg.init_action and not ckpt else None  # likewise
    reference = None
    if cfg.constraint is not None and "reference" in cfg.constraint and not ckpt:
        reference = load_reference(cfg.constraint)  # likewise
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, RUN_CONFIG), "w") as fh:
        yaml.safe_dump(
            {**dataclasses.asdict(cfg), "name": name, OBS_LAYOUT_KEY: run_obs_layout(cfg.env_kwargs)},
            fh,
            sort_keys=False,
        )
    with open(os.path.join(run_dir, RUN_GIT_COMMIT), "w") as fh:
        fh.write(git_commit() + "\n")

    # Small MLPs: one torch thread, so the env workers keep the other cores.
    torch.set_num_threads(TORCH_THREADS)
    # A resumed run's envs start from other training seeds than the first start's.
    resumes = int(state.get("resumes", -1)) + 1 if ckpt else 0
    env_seed = cfg.seed + cfg.n_envs * resumes
    venv = make_train_env(cfg, env_seed)
    native = cfg.vec_env == "native"
    eval_env: VecEnv = DummyVecEnv(
        [make_env_fn(cfg.env_id, cfg.env_kwargs, cfg.seed, 0, eval_seeds=VALIDATION_SEEDS, monitor=not native)]
    )
    if native:  # the same wrapper stack as the training env, for VecNormalize's sync
        eval_env = VecMonitor(eval_env, info_keywords=MONITOR_KEYS)
    if cfg.normalize:
        if ckpt:
            venv = VecNormalize.load(os.path.join(ckpt, RUN_VECNORMALIZE), venv)
        else:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=True)
        eval_env = VecNormalize(eval_env, norm_obs=True, norm_reward=False, training=False)

    algo_cls = algorithm_class(cfg.algo)
    tb_dir = os.path.join(run_dir, "tensorboard")
    if ckpt:
        model = cast("type[BaseAlgorithm]", algo_cls).load(  # PPO or SAC
            os.path.join(ckpt, RUN_MODEL), env=venv, device="cpu", tensorboard_log=tb_dir, verbose=verbose
        )
        if os.path.exists(os.path.join(ckpt, REPLAY_BUFFER)):  # written only for an off-policy model (SAC)
            cast("OffPolicyAlgorithm", model).load_replay_buffer(os.path.join(ckpt, REPLAY_BUFFER))
    else:
        model = algo_cls(
            cfg.policy,
            venv,
            seed=cfg.seed,
            verbose=verbose,
            policy_kwargs=policy_kwargs(cfg),
            tensorboard_log=tb_dir,
            device="cpu",
            **_algo_kwargs(cfg),
        )
        if init is not None:
            assert cfg.init_from is not None  # init is loaded only from a cfg.init_from
            start_from(model, venv, init, cfg.init_from)
        if start_action is not None:
            start_at_action(model, start_action)
    eval_cb = None
    if cfg.eval_freq:
        eval_cb = _seeded_eval_callback(  # EvalCallback syncs the VecNormalize statistics itself
            eval_env,
            n_eval_episodes=cfg.n_eval_episodes,
            eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
            log_path=run_dir,
            callback_on_new_best=_best_saver(run_dir),
            deterministic=True,
            verbose=verbose,
        )
        if ckpt:
            _restore_eval_history(eval_cb, ckpt, state, model.num_timesteps // cfg.n_envs)
    saver = _checkpoint_callback(run_dir, cfg.checkpoint_freq, eval_cb, resumes)
    keeper = None
    if cfg.constraint is not None:  # the reward's weights move to keep it (checked with the config)
        keeper = constraint_callback(cfg.constraint, cfg.env_id, cfg.env_kwargs, run_dir, bool(ckpt), reference)
    callbacks = [c for c in (keeper, eval_cb, saver) if c is not None]
    t0 = time.time()
    remaining = cfg.total_timesteps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining if ckpt else cfg.total_timesteps,
                callback=CallbackList(callbacks),
                progress_bar=cfg.progress_bar,
                reset_num_timesteps=not ckpt,
            )
    except KeyboardInterrupt:
        saver.save_interrupted(model)
        _close_quietly(venv, eval_env)
        raise
    if cfg.checkpoint_freq:
        saver.save(model)  # the finished state: a later --resume has nothing left to do
    model.save(os.path.join(run_dir, RUN_MODEL))
    if cfg.normalize:
        venv.save(os.path.join(run_dir, RUN_VECNORMALIZE))
    with open(os.path.join(run_dir, "train_info.yaml"), "w") as fh:
        yaml.safe_dump(
            {
                "wall_seconds": round(time.time() - t0, 1),
                "total_timesteps": cfg.total_timesteps,
                "num_timesteps": int(model.num_timesteps),
                "resumed_from": int(state.get("num_timesteps", 0)),
                "resumes": resumes,
            },
            fh,
        )
    venv.close()
    eval_env.close()
    return run_dir


#: SB3's default SAC replay buffer (transitions).
SAC_BUFFER_SIZE = 1_000_000


def _algo_kwargs(cfg: TrainConfig) -> dict:
    """The config's algorithm keywords; SAC's replay buffer, unless set, no larger than the run.

    SB3 allocates and checkpoints the whole buffer: 1e6 transitions of the 89-number
    observation are about 0.7 GB a checkpoint. A buffer that holds the whole run never drops a
    transition, so training is the same; a run resumed with a larger ``total_timesteps`` keeps
    the buffer it was made with (oldest transitions dropped first).
    """
    kwargs = dict(cfg.algo_kwargs)
    if cfg.algo == "sac":
        kwargs.setdefault("buffer_size", min(SAC_BUFFER_SIZE, cfg.total_timesteps))
    return kwargs


def resume(run_dir: str, verbose: int = 1, **overrides: Any) -> str:
    """Continue the run in ``run_dir`` from its last checkpoint.

    The run keeps its own config.yaml; ``overrides`` such as ``total_timesteps`` replace keys.
    """
    path = os.path.join(run_dir, RUN_CONFIG)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{run_dir}: not a run directory (no config.yaml)")
    run_dir = os.path.normpath(run_dir)
    cfg = load_config(
        path, **{**overrides, "runs_dir": os.path.dirname(run_dir) or ".", "name": os.path.basename(run_dir)}
    )
    return train(cfg, verbose=verbose, resume=True)


# ------------------------------------------------------------------ starting from a trained tuner
def _init_record(directory: str) -> tuple[dict, dict[str, str] | None]:
    """The config.yaml of ``directory`` and its SHA-256 record (None: a run without SHA256SUMS).

    The config is checked against the record before anything is unpickled.
    """
    from ..common.errors import UsageError
    from .integrity import MANIFEST_NAME, read_manifest, verified_reader
    from .validate import check_run_dir

    check_run_dir(directory)
    manifest = os.path.join(directory, MANIFEST_NAME)
    sha256 = read_manifest(manifest) if os.path.isfile(manifest) else None
    doc = yaml.safe_load(verified_reader(directory, sha256)("config.yaml"))
    if not isinstance(doc, dict) or "algo" not in doc:
        raise UsageError(f"--init-from {directory}: its config.yaml is not a jerkadm run's (no algo)")
    return doc, sha256


def check_init_from(cfg: TrainConfig) -> None:
    """Refuse, by name, a ``cfg.init_from`` that ``cfg`` cannot start from; nothing is unpickled.

    Refused: one whose algo, observation layout or decision delay differ from ``cfg``'s, or whose
    VecNormalize statistics ``cfg.normalize`` cannot take.

    Raises:
        UsageError: naming what differs, with both values.
    """
    from ..common.errors import UsageError
    from .integrity import RUN_MODEL_FILES, verified_reader

    assert cfg.init_from is not None
    doc, sha256 = _init_record(cfg.init_from)
    where = f"--init-from {cfg.init_from}"
    if sha256 is not None:  # a shipped model: every file it loads matches its record, before anything else
        read = verified_reader(cfg.init_from, sha256)
        for name in RUN_MODEL_FILES:
            if os.path.isfile(os.path.join(cfg.init_from, name)):
                read(name)
    if doc["algo"] != cfg.algo:
        raise UsageError(f"{where}: algo {doc['algo']!r} differs from the config's {cfg.algo!r}")
    theirs, ours = doc.get(OBS_LAYOUT_KEY) or {}, run_obs_layout(cfg.env_kwargs)
    # a run recorded before decisions were delayed applied them at once (tick 0), as evaluate reads it
    delay_theirs, delay_ours = int(theirs.get("decision_delay", 0)), int(ours["decision_delay"])
    if delay_theirs != delay_ours:
        raise UsageError(f"{where}: decision_delay {delay_theirs} ticks differs from the config's {delay_ours}")
    differ = sorted(k for k in ours if k in theirs and k != "decision_delay" and theirs[k] != ours[k])
    if differ:
        raise UsageError(
            f"{where}: observation layout differs from the config's in {differ}: "
            f"{ {k: theirs[k] for k in differ} } against { {k: ours[k] for k in differ} }"
        )
    has_stats = os.path.isfile(os.path.join(cfg.init_from, "vecnormalize.pkl"))
    if has_stats != bool(cfg.normalize):
        what = "has VecNormalize statistics" if has_stats else "has no VecNormalize statistics"
        raise UsageError(f"{where}: it {what}, the config has normalize: {bool(cfg.normalize)}")


def load_init(cfg: TrainConfig):
    """The trained tuner of ``cfg.init_from`` (:class:`agents.training.runs.TrainedPolicy`).

    Loaded once :func:`check_init_from` passes: through :func:`agents.training.runs.load_shipped` where it
    has a SHA256SUMS, else as a run you trust.
    """
    from .runs import load_checked

    check_init_from(cfg)
    assert cfg.init_from is not None
    return load_checked(cfg.init_from)


def start_from(model, venv, init, where: str) -> None:
    """Give ``model`` the weights of ``init`` (a TrainedPolicy), and ``venv`` its statistics.

    ``venv`` (a VecNormalize, if normalising) gets the observation and return statistics of ``init``.
    """
    import copy

    from stable_baselines3.common.vec_env import VecNormalize

    from ..common.errors import UsageError

    try:
        model.policy.load_state_dict(init.model.policy.state_dict())
    except RuntimeError as exc:
        first = str(exc).splitlines()[1:2] or [str(exc)]
        raise UsageError(
            f"--init-from {where}: its network differs from the config's policy_kwargs: {first[0].strip()}"
        ) from None
    if isinstance(venv, VecNormalize) and init.obs_normalizer is not None:
        venv.obs_rms = copy.deepcopy(init.obs_normalizer.obs_rms)
        venv.ret_rms = copy.deepcopy(init.obs_normalizer.ret_rms)


#: The weight scale of the layer that outputs the mean action, once it starts at an action:
#: SB3's own orthogonal gain for PPO's ``action_net``, so the mean stays near the action at first.
INIT_ACTION_GAIN = 0.01
#: How close to +-1 a SAC mean may start (its tanh squashing reaches +-1 only at infinity).
SAC_ACTION_EDGE = 1.0 - 1e-4


def read_init_action(cfg: TrainConfig) -> list[float]:
    """The action of the BestFixed JSON ``cfg.init_action`` (``jerkadm tune-fixed``), checked.

    Any BestFixed may start any run whose action has its size (the codec is the same): the one of
    another task, or of the default draws for a run centred on a plant config, is a starting point.

    Raises:
        UsageError: the file cannot be read, or its action is not finite numbers in [-1, 1].
    """
    from ..common.parsing import best_fixed_action

    assert cfg.init_action is not None
    return best_fixed_action(cfg.init_action, f"init_action {cfg.init_action}")


def start_at_action(model, action: list[float]) -> None:
    """Make the new policy's mean action ``action`` (in the action space's [-1, 1] units).

    The output layer's bias becomes the action (SAC: its tanh pre-image) and its weights are scaled to
    :data:`INIT_ACTION_GAIN`, so at an all-zero hidden layer the mean is exactly ``action`` and near it
    elsewhere: training explores around a fixed setting (a residual on BestFixed) instead of the
    middle of the ranges. Exploration noise is the policy's own (``log_std_init``).

    Raises:
        UsageError: ``action`` has another size than the action space.
    """
    import numpy as np
    import torch

    from ..common.errors import UsageError

    size = int(np.prod(model.action_space.shape))
    if len(action) != size:
        raise UsageError(f"init_action: {len(action)} numbers for an action space of {size}")
    mean = np.asarray(action, dtype=np.float64)
    layer = getattr(model.policy, "action_net", None)
    if layer is None:  # SAC: the actor's mean layer, squashed by tanh
        layer = model.actor.mu
        mean = np.arctanh(np.clip(mean, -SAC_ACTION_EDGE, SAC_ACTION_EDGE))
    with torch.no_grad():
        weight = layer.weight
        weight.mul_(INIT_ACTION_GAIN / max(float(torch.linalg.matrix_norm(weight, ord=2)), INIT_ACTION_GAIN))
        layer.bias.copy_(torch.as_tensor(mean, dtype=layer.bias.dtype))


def with_plant_config(cfg: TrainConfig, path: str) -> TrainConfig:
    """``cfg`` with its env's draws centred on the plant config at ``path``, and the plant config recorded.

    The draws (:func:`agents.training.plant_config.plant_randomization`) are merged into ``env_kwargs``
    (the plant config's ranges and values win).

    Raises:
        UsageError: the config draws from a mixture (``randomization_mix``), whose components would
            replace the plant config's ranges in their episodes.
    """
    from ..common.errors import UsageError
    from .integrity import file_sha256
    from .plant_config import load_plant_config, plant_randomization

    if cfg.env_kwargs.get("randomization_mix"):
        raise UsageError(
            f"--plant-config {path}: the config draws from a mixture (env_kwargs.randomization_mix), whose "
            "components would replace your robot's ranges; use a config without one (e.g. configs/shipped_pole.yaml)"
        )
    doc = load_plant_config(path)
    plant = plant_randomization(doc)
    env_kwargs = dict(cfg.env_kwargs)
    for key in ("randomization", "overrides"):
        if key in plant:
            env_kwargs[key] = {**dict(env_kwargs.get(key) or {}), **plant[key]}
    if "deadtime" in plant:
        env_kwargs["deadtime"] = plant["deadtime"]
    record = {"path": path, "sha256": file_sha256(path), **doc}
    return dataclasses.replace(cfg, env_kwargs=env_kwargs, plant_config=record)


# ------------------------------------------------------------------ checkpoints
#: Under a run directory: one folder per checkpoint, and the file naming the latest.
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_POINTER = "latest.json"
CHECKPOINT_STATE = "state.json"
REPLAY_BUFFER = "replay_buffer.pkl"


def _read_json(path: str) -> dict:
    import json

    with open(path) as fh:
        return json.load(fh)


def _fsync_tree(path: str) -> None:
    for root, _, files in os.walk(path):
        for f in files:
            with open(os.path.join(root, f), "rb") as fh:
                os.fsync(fh.fileno())


def latest_checkpoint(run_dir: str) -> str | None:
    """The folder of the run's latest complete checkpoint, or None."""
    pointer = os.path.join(run_dir, CHECKPOINT_DIR, CHECKPOINT_POINTER)
    if not os.path.exists(pointer):
        return None
    return os.path.join(run_dir, CHECKPOINT_DIR, _read_json(pointer)["dir"])


def write_checkpoint(run_dir: str, model, state: dict, eval_history: dict | None = None) -> str:
    """Write a checkpoint of ``model`` atomically; return its folder.

    Everything goes into a temporary folder first (model.zip, vecnormalize.pkl, the SAC replay
    buffer, evaluations.npz, state.json with the timestep count), which is fsynced and renamed
    into place; only then is ``checkpoints/latest.json`` replaced (write, then rename). A kill
    at any point leaves the previous checkpoint the latest one, intact.
    """
    import json
    import shutil
    import tempfile

    import numpy as np
    from stable_baselines3.common.base_class import BaseAlgorithm

    root = os.path.join(run_dir, CHECKPOINT_DIR)
    os.makedirs(root, exist_ok=True)
    steps = int(state["num_timesteps"])
    final = f"step_{steps:012d}_{int(time.time() * 1e6):x}"
    tmp = tempfile.mkdtemp(prefix=".tmp-", dir=root)
    try:
        model.save(os.path.join(tmp, RUN_MODEL))
        vecnorm = model.get_vec_normalize_env() if isinstance(model, BaseAlgorithm) else None
        if vecnorm is not None:
            vecnorm.save(os.path.join(tmp, RUN_VECNORMALIZE))
        if getattr(model, "replay_buffer", None) is not None:
            model.save_replay_buffer(os.path.join(tmp, REPLAY_BUFFER))
        if eval_history is not None:
            np.savez(os.path.join(tmp, "evaluations.npz"), **eval_history)
        with open(os.path.join(tmp, CHECKPOINT_STATE), "w") as fh:
            json.dump(state, fh)
        _fsync_tree(tmp)
        os.rename(tmp, os.path.join(root, final))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    previous = latest_checkpoint(run_dir)
    pointer_tmp = os.path.join(root, f".{CHECKPOINT_POINTER}.{os.getpid()}")
    with open(pointer_tmp, "w") as fh:
        json.dump({"dir": final, "num_timesteps": steps}, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(pointer_tmp, os.path.join(root, CHECKPOINT_POINTER))
    # keep this one and the one before; drop older ones and what killed writes left
    keep = {final, os.path.basename(previous) if previous else None}
    for old in os.listdir(root):
        if (old.startswith("step_") or old.startswith(".tmp-")) and old not in keep:
            shutil.rmtree(os.path.join(root, old), ignore_errors=True)
    return os.path.join(root, final)


def _eval_history(eval_cb) -> dict | None:
    if eval_cb is None:
        return None
    return {
        "timesteps": eval_cb.evaluations_timesteps,
        "results": eval_cb.evaluations_results,
        "ep_lengths": eval_cb.evaluations_length,
    }


def _restore_eval_history(eval_cb, ckpt: str, state: dict, n_calls: int) -> None:
    """Give a new EvalCallback the history and schedule the checkpoint's one had."""
    import numpy as np

    path = os.path.join(ckpt, "evaluations.npz")
    if os.path.exists(path):
        with np.load(path) as doc:
            eval_cb.evaluations_timesteps = [int(t) for t in doc["timesteps"]]
            eval_cb.evaluations_results = [list(r) for r in doc["results"]]
            eval_cb.evaluations_length = [list(n) for n in doc["ep_lengths"]]
    eval_cb.best_mean_reward = float(state.get("best_mean_reward", -np.inf))
    eval_cb.last_mean_reward = float(state.get("last_mean_reward", -np.inf))
    eval_cb.n_calls = n_calls  # evaluations stay on the uninterrupted run's schedule


def _checkpoint_callback(run_dir: str, freq: int, eval_cb, resumes: int):
    """A callback that checkpoints every ``freq`` env steps (0: only on Ctrl-C), between rollouts.

    Between rollouts (at a rollout's start, after the previous one was trained on) the model,
    its timestep count and the replay buffer agree, so PPO resumes on the same rollout
    boundaries as an uninterrupted run.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpointer(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.last_saved: int | None = None
            self.rollout_start: int | None = None

        def _on_training_start(self) -> None:
            self.last_saved = self.rollout_start = self.model.num_timesteps

        def _on_rollout_start(self) -> None:
            self.rollout_start = self.model.num_timesteps
            assert self.last_saved is not None  # set in _on_training_start, which SB3 calls first
            if freq and self.model.num_timesteps - self.last_saved >= freq:
                self.save(self.model)

        def _on_step(self) -> bool:
            return True

        def save(self, model) -> str:
            self.last_saved = model.num_timesteps
            state: dict[str, Any] = {"num_timesteps": int(model.num_timesteps), "resumes": resumes}
            if eval_cb is not None:
                state.update(
                    best_mean_reward=float(eval_cb.best_mean_reward), last_mean_reward=float(eval_cb.last_mean_reward)
                )
            return write_checkpoint(run_dir, model, state, _eval_history(eval_cb))

        def save_interrupted(self, model) -> str:
            """On Ctrl-C: checkpoint ``model``; an on-policy algorithm drops its unfinished rollout.

            Its count goes back to the rollout's start; gradient steps already taken on it, if the Ctrl-C
            came during its update, stay in the weights.
            """
            from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

            if isinstance(model, OnPolicyAlgorithm) and self.rollout_start is not None:
                model.num_timesteps = self.rollout_start
            path = self.save(model)
            print(
                f"interrupted at {model.num_timesteps} env steps; checkpoint {path}\n"
                f"resume with: jerkadm train --resume {run_dir}",
                flush=True,
            )
            return path

    return Checkpointer()


def _close_quietly(*venvs) -> None:
    """Close vector envs whose workers a Ctrl-C may have killed already."""
    for v in venvs:
        with contextlib.suppress(EOFError, BrokenPipeError, ConnectionResetError, OSError):
            v.close()


#: Under a run directory: the checkpoint with the best mean return on the validation episodes,
#: itself a run directory (config, model, VecNormalize statistics) that ``load_run`` reads.
BEST_DIR = "best"
#: In ``BEST_DIR``: when it was chosen, and on which validation episodes.
BEST_SELECTION = "selection.json"


def _best_saver(run_dir: str):
    """A callback for EvalCallback's ``callback_on_new_best``: write ``run_dir/best/`` as a whole run.

    SB3's own ``best_model_save_path`` writes the model alone; a normalised policy also needs the
    VecNormalize statistics it was evaluated with (those of the training env at that moment, which
    EvalCallback has just copied to its eval env). The folder is written beside and renamed into
    place, so a kill leaves the previous best intact.
    """
    import json
    import shutil
    import tempfile

    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    from jerkadm_env.envs import VALIDATION_SEEDS

    class BestSaver(BaseCallback):
        def _on_step(self) -> bool:
            parent = self.parent
            assert isinstance(parent, EvalCallback)  # EvalCallback sets itself as parent
            tmp = tempfile.mkdtemp(prefix=".best-", dir=run_dir)
            self.model.save(os.path.join(tmp, RUN_MODEL))
            vecnorm = self.model.get_vec_normalize_env()
            if vecnorm is not None:
                vecnorm.save(os.path.join(tmp, RUN_VECNORMALIZE))
            shutil.copy2(os.path.join(run_dir, RUN_CONFIG), os.path.join(tmp, RUN_CONFIG))
            with open(os.path.join(tmp, BEST_SELECTION), "w") as fh:
                json.dump(
                    {
                        "num_timesteps": int(self.model.num_timesteps),
                        "mean_validation_return": float(parent.best_mean_reward),
                        "validation_seeds": [int(s) for s in VALIDATION_SEEDS[: parent.n_eval_episodes]],
                    },
                    fh,
                    indent=1,
                )
            _fsync_tree(tmp)
            final = os.path.join(run_dir, BEST_DIR)
            old = None
            if os.path.exists(final):
                old = tempfile.mkdtemp(prefix=".best-old-", dir=run_dir)
                os.rename(final, os.path.join(old, BEST_DIR))
            os.rename(tmp, final)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
            return True

    return BestSaver()


def _seeded_eval_callback(eval_env, **kwargs):
    """An EvalCallback that plays the same validation episodes at every evaluation."""
    from stable_baselines3.common.callbacks import EvalCallback

    class SeededEvalCallback(EvalCallback):
        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.env_method("restart")
            return super()._on_step()

    return SeededEvalCallback(eval_env, **kwargs)


def main(argv: list[str] | None = None) -> int:
    from ..common.errors import CliParser
    from .validate import check_env_config, checked_train_config

    p = CliParser(prog="jerkadm train", description="Train a tuning policy (SB3) from a YAML config.")
    p.add_argument("--config", help="YAML config (see agents/training/train.py)")
    p.add_argument("--name", help="run name (directory under runs_dir)")
    p.add_argument("--total-timesteps", type=int, dest="total_timesteps")
    p.add_argument("--seed", type=int)
    p.add_argument("--runs-dir", dest="runs_dir")
    p.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue runs/NAME from its last checkpoint (--total-timesteps may extend it)",
    )
    p.add_argument(
        "--plant-config",
        metavar="FILE",
        help="a plant config from jerkadm identify: the env's draws centred on it (value +- 2 standard errors)",
    )
    p.add_argument(
        "--init-from",
        metavar="DIR",
        help="fine-tune a trained tuner (models/<name>, checked against its SHA256SUMS, or runs/NAME)",
    )
    p.add_argument(
        "--init-action",
        metavar="FILE",
        help="start the new policy's mean action at a BestFixed's (the JSON of jerkadm tune-fixed)",
    )
    args = p.parse_args(argv)
    try:
        if args.resume:
            if (
                args.config
                or args.name
                or args.seed is not None
                or args.runs_dir
                or args.plant_config
                or args.init_from
                or args.init_action
            ):
                p.error("--resume takes the run's own config; only --total-timesteps may go with it")
            run = resume(args.resume, total_timesteps=args.total_timesteps)
        else:
            cfg = checked_train_config(
                args.config,
                name=args.name,
                total_timesteps=args.total_timesteps,
                seed=args.seed,
                runs_dir=args.runs_dir,
                init_from=args.init_from,
                init_action=args.init_action,
            )
            if args.plant_config:
                cfg = with_plant_config(cfg, args.plant_config)
                check_env_config(cfg.env_id, cfg.env_kwargs)
            if cfg.init_from:
                check_init_from(cfg)
            if cfg.init_action:
                read_init_action(cfg)
            run = train(cfg)
    except KeyboardInterrupt:
        return INTERRUPTED_EXIT
    print(f"run: {run}")
    return 0
