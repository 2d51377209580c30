"""A training run's directory, read back: the saved model with its observation normalisation.

:func:`load_run` loads ``runs/<name>/`` (or a shipped ``models/<name>/``) as a
:class:`TrainedPolicy` with SB3's ``predict()``; :func:`load_shipped` does so only after every
file matches the run's ``SHA256SUMS``. Training reads runs too (``--init-from``), so they live
here, below evaluation.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Mapping
from typing import TYPE_CHECKING, cast

import numpy as np

from .integrity import MANIFEST_NAME, IntegrityError, read_manifest, verified_reader

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

__all__ = ["ObservationLayoutError", "TrainedPolicy", "load_checked", "load_run", "load_shipped"]


class ObservationLayoutError(ValueError):
    """A run's recorded observation layout is not the env's (an older layout, or other env kwargs)."""


#: Env kwargs that choose the episodes (the draws of the robot and the world, a pinned deadtime, the
#: length) and how they are scored (the reward's weights, band and stop penalty), not what a policy
#: observes or how it acts. A trained policy keeps them apart (``trained_draws``): an evaluation
#: plays and scores every policy on the same episodes, the ones its caller asks for.
EPISODE_KWARGS = (
    "randomize",
    "randomization",
    "randomization_mix",
    "overrides",
    "deadtime",
    "episode_seconds",
    "vibration_weight",
    "responsiveness_weight",
    "stop_penalty",
    "vibration_window",
    "vibration_cutoff_hz",
)


class TrainedPolicy:
    """A saved SB3 model with the observation normalisation it was trained with.

    ``predict`` takes raw env observations, like the baselines' does. ``env_kwargs`` are the env
    kwargs the model needs (its observation, its actions, its decision delay): every evaluator
    applies them to the model's episodes. The kwargs it was trained with that only chose its
    episodes (:data:`EPISODE_KWARGS`, e.g. the draws of ``jerkadm train --plant-config``) are
    ``trained_draws``, and ``trained_preference`` its w: :meth:`run_kwargs` holds all of them, for
    an evaluation on the episodes it was trained on.
    """

    def __init__(
        self,
        name: str,
        model,
        obs_normalizer=None,
        env_id: str | None = None,
        env_kwargs: dict | None = None,
        obs_layout: dict | None = None,
    ):
        from jerkadm_env.envs.tuning_env import OBS_LAYOUT_VERSION

        self.name = name
        self.model = model
        self.obs_normalizer = obs_normalizer
        self.env_id = env_id
        kwargs = dict(env_kwargs or {})
        #: the preference it was trained with ("random", a w, or None); the evaluation sets the episode's own
        self.trained_preference = kwargs.pop("preference", None)
        #: the draws it was trained on (EPISODE_KWARGS): not applied unless an evaluation asks for them
        self.trained_draws = {key: kwargs.pop(key) for key in EPISODE_KWARGS if key in kwargs}
        self.env_kwargs = kwargs
        size = int(np.prod(model.observation_space.shape))
        self.obs_layout = dict(obs_layout or {"version": OBS_LAYOUT_VERSION, "size": size})
        if self.obs_layout["size"] != size:
            raise ObservationLayoutError(
                f"{name}: config.yaml records an observation of size {self.obs_layout['size']}, the model takes {size}"
            )

    def run_kwargs(self) -> dict:
        """The env kwargs it was trained with: :attr:`env_kwargs`, its draws and its preference."""
        pref = self.trained_preference
        return {**self.env_kwargs, **self.trained_draws, **({"preference": pref} if pref is not None else {})}

    def check_env(self, env) -> None:
        """Raise ObservationLayoutError unless ``env``'s observation is the one the model was trained on."""
        from jerkadm_env.envs.tuning_env import OBS_LAYOUT_VERSION

        base = getattr(env, "unwrapped", env)
        want = getattr(
            base, "obs_layout", {"version": OBS_LAYOUT_VERSION, "size": int(np.prod(env.observation_space.shape))}
        )
        have = self.obs_layout
        # a run recorded before decisions were delayed applied them at once (tick 0)
        trained_delay, env_delay = have.get("decision_delay", 0), want.get("decision_delay", 0)
        if trained_delay != env_delay:
            raise ObservationLayoutError(
                f"{self.name}: trained with decision_delay {trained_delay} ticks (each decision applied that many "
                f"ticks into its window), but the env applies decisions at tick {env_delay}; retrain it, or "
                f"evaluate it with decision_delay={trained_delay}"
            )
        if have["version"] != want["version"] or have["size"] != want["size"]:
            raise ObservationLayoutError(
                f"{self.name}: trained on observation layout version {have['version']} of size {have['size']}"
                f"{' with w' if have.get('preference') else ''}, but the env gives version {want['version']} of size "
                f"{want['size']}{' with w' if want.get('preference') else ''}; retrain it, or evaluate it on the env "
                f"kwargs it was trained with"
            )

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict`` on ``observation``, normalised by the run's VecNormalize (if any); (action, state)."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def load_run(
    run_dir: str, name: str | None = None, model_file: str = "model.zip", sha256: Mapping[str, str] | None = None
) -> TrainedPolicy:
    """Load ``runs/<name>/``: its model, VecNormalize statistics and config.

    The model (cloudpickle inside SB3's zip) and ``vecnormalize.pkl`` are
    pickles: loading them runs code their author chose. Load only runs you
    trust. With ``sha256`` ({file name: hex SHA-256}, e.g.
    :func:`agents.training.integrity.read_manifest`), every file is checked before it
    is unpickled, and a file without a record is refused.

    Raises:
        agents.training.integrity.IntegrityError: a file's hash does not match or is not recorded.
    """
    import io

    import torch
    import yaml

    from .config import RUN_CONFIG, RUN_VECNORMALIZE, TORCH_THREADS, algorithm_class

    # a small MLP: one torch thread (more only spin against the simulator on a small machine)
    torch.set_num_threads(TORCH_THREADS)
    read = verified_reader(run_dir, sha256)
    cfg = yaml.safe_load(read(RUN_CONFIG))
    algo = algorithm_class(cfg["algo"])
    model = cast("type[BaseAlgorithm]", algo).load(io.BytesIO(read(model_file)), device="cpu")  # PPO or SAC
    normalizer = None
    if os.path.exists(os.path.join(run_dir, RUN_VECNORMALIZE)):
        normalizer = pickle.loads(read(RUN_VECNORMALIZE))
        normalizer.training = False
        normalizer.norm_reward = False
    policy = TrainedPolicy(
        name or cfg.get("name") or os.path.basename(run_dir),
        model,
        normalizer,
        cfg["env_id"],
        cfg.get("env_kwargs"),
        cfg.get("obs_layout"),
    )
    from jerkadm_env.envs.tuning_env import OBS_LAYOUT_VERSION

    if policy.obs_layout["version"] != OBS_LAYOUT_VERSION:
        raise ObservationLayoutError(
            f"{run_dir}: trained on observation layout version {policy.obs_layout['version']}, "
            f"this jerkadm has version {OBS_LAYOUT_VERSION}; retrain it"
        )
    return policy


def load_shipped(run_dir: str, name: str | None = None):
    """A run shipped in the repository, loaded with every file checked against ``run_dir/SHA256SUMS``.

    Raises:
        IntegrityError: no record, or a file that does not match it or is not in it.
    """
    manifest = os.path.join(run_dir, MANIFEST_NAME)
    if not os.path.isfile(manifest):
        raise IntegrityError(f"{run_dir} has no {MANIFEST_NAME}: a shipped run must record its SHA-256 hashes")
    return load_run(run_dir, name=name, sha256=read_manifest(manifest))


def load_checked(run_dir: str, name: str | None = None) -> TrainedPolicy:
    """A run directory's tuner: through :func:`load_shipped` where it has a SHA256SUMS, else :func:`load_run`.

    A shipped model's files are checked against its record before anything is unpickled; a run
    without one is a run you trust.
    """
    if os.path.isfile(os.path.join(run_dir, MANIFEST_NAME)):
        return load_shipped(run_dir, name=name)
    return load_run(run_dir, name=name)
