"""jerkadm: jerk-limited admittance control (Mae & Kikuuwe) on a simulated UR3e.

The library is layered; each subpackage imports only the ones below it (docs/architecture.md):

- :mod:`jerkadm_env.paper`: the paper's claims in simulation (reproduce, demo).
- :mod:`jerkadm_env.envs`: the Gymnasium envs (registration, codec, measure, env, vector env).
- :mod:`jerkadm_env.tasks`: the tasks and the :class:`~jerkadm_env.tasks.experiment.Experiment`
  that joins a task, the plant and the loop.
- :mod:`jerkadm_env.loop`: one 2 ms control tick, and a compiled window of them.
- :mod:`jerkadm_env.robots`: the UR3e (kinematics, gravity, sensing), in MuJoCo (``sim``) and
  over RTDE (``rtde``).
- :mod:`jerkadm_env.control`: eq. (24) of the paper, numpy (and numba) only; the ``Status`` enum.
- :mod:`jerkadm_env.metrics`: pure functions of arrays.

Importing the package registers the env ids with Gymnasium (string entry points), but without
importing Gymnasium: when it is not loaded yet, the ids are registered as soon as it is, so that
``import jerkadm_env.control`` needs numpy only.
"""

__version__ = "0.1.0"

import importlib.util as _importlib_util
import sys as _sys

from .envs.registration import register_envs as _register_envs


class _RegisterOnGymnasiumImport:
    """A meta-path finder that registers the env ids right after ``gymnasium`` is imported."""

    def find_spec(self, name, path=None, target=None):  # noqa: D102
        if name != "gymnasium":
            return None
        _sys.meta_path.remove(self)
        spec = _importlib_util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module):
            exec_module(module)
            _register_envs()

        spec.loader.exec_module = exec_then_register
        return spec


if "gymnasium" in _sys.modules:
    _register_envs()
elif not any(isinstance(f, _RegisterOnGymnasiumImport) for f in _sys.meta_path):
    _sys.meta_path.insert(0, _RegisterOnGymnasiumImport())
