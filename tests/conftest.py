"""Test session setup: pick a working offscreen OpenGL backend, or none.

MuJoCo reads MUJOCO_GL when it is first imported, and importing it with a
backend whose library is missing fails outright. So before any test imports
mujoco, probe the backends in subprocesses: keep MUJOCO_GL if it works, else
use the first of egl, osmesa that does, else unset it (render tests skip).
"""

from __future__ import annotations

import os
import subprocess
import sys

_PROBE = "import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8).close()"


def _works(backend: str) -> bool:
    env = {**os.environ, "MUJOCO_GL": backend}
    try:
        return subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def _choose_gl_backend() -> None:
    wanted = os.environ.get("MUJOCO_GL")
    for backend in ([wanted] if wanted else []) + ["egl", "osmesa"]:
        if _works(backend):
            os.environ["MUJOCO_GL"] = backend
            return
    os.environ.pop("MUJOCO_GL", None)


_choose_gl_backend()


import pytest  # noqa: E402  (after the backend choice, which must precede any mujoco import)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A training run directory from a few hundred env steps of PPO (one env, no evaluations)."""
    from agents.training.train import TrainConfig, train

    cfg = TrainConfig(
        env_id="jerkadm/PoleContact-v0",
        n_envs=1,
        total_timesteps=64,
        algo_kwargs={"n_steps": 64, "batch_size": 32},
        eval_freq=0,
        progress_bar=False,
        runs_dir=str(tmp_path_factory.mktemp("runs")),
        name="tiny",
    )
    return train(cfg, verbose=0)


# --------------------------------------------------------------- PostgreSQL
@pytest.fixture(scope="session")
def pg_server():
    """A PostgreSQL server of the session's own on 127.0.0.1 (tests/pgserver.py).

    Skipped where PostgreSQL or the psycopg driver is missing, except under CI=true, where
    that is an error: the distributed tests must run there.
    """
    from pgserver import PostgresServer, find_pg_bin

    missing = None
    if find_pg_bin() is None:
        missing = "PostgreSQL is not installed (no initdb/pg_ctl); .ci/run installs it with apt-get"
    else:
        try:
            import psycopg  # noqa: F401
        except ImportError:
            missing = 'no PostgreSQL driver: pip install -e ".[distributed]"'
    if missing:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(missing)
        pytest.skip(missing)
    server = PostgresServer().start()
    yield server
    server.stop()
