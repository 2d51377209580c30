"""The import rules of docs/architecture.md: no cycles, arrows only point down, light imports.

The graph is read from the source (ast), not by importing: every ``import`` and ``from ... import``
of every module of ``jerkadm_env`` and ``agents``, the ones inside functions included.
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGES = ("jerkadm_env", "agents")

#: Each room of jerkadm_env, from the bottom up: a module may import its own room and the rooms
#: below it, never one above.
ENV_LAYERS = {
    "control": 0,
    "metrics": 0,
    "robots": 1,
    "loop": 2,
    "tasks": 3,
    "envs": 4,
    "paper": 5,
}
#: Old module paths kept as thin re-exports, and the room each one stands for.
ENV_OLD_PATHS = {"controller": "control"}
#: What each room of jerkadm_env may import besides itself (stricter than the layer order).
ENV_ALLOWED = {
    "control": set(),
    "metrics": set(),
    "robots": {"control"},
}

#: The rooms of agents, from the bottom up (the same rule as ENV_LAYERS).
AGENT_LAYERS = {
    "common": 0,
    "training": 1,
    "evaluation": 2,
    "search": 3,
    "deploy": 3,
    "cli": 4,
}
#: Old module paths of agents kept as thin re-exports, and the room each one stands for.
AGENT_OLD_PATHS = {"integrity": "evaluation"}


def _modules() -> dict[str, tuple[pathlib.Path, bool]]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            if is_package:
                parts = parts[:-1]
            found[".".join(parts)] = (path, is_package)
    return found


MODULES = _modules()


def _imports(name: str) -> set[str]:
    """The modules of jerkadm_env and agents that module ``name`` imports (its ancestors left out:
    Python imports a module's packages before the module, so they are no arrow of its own)."""
    path, is_package = MODULES[name]
    package = name.split(".") if is_package else name.split(".")[:-1]
    targets: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            candidates = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            # ``from pkg import sub`` imports the submodule; ``from mod import name`` the module
            candidates = [f"{module}.{alias.name}" for alias in node.names if f"{module}.{alias.name}" in MODULES]
            if not candidates:
                candidates = [module]
        else:
            continue
        for candidate in candidates:
            # the longest known module that the dotted name starts with
            parts = candidate.split(".")
            while parts and ".".join(parts) not in MODULES:
                parts.pop()
            target = ".".join(parts)
            if target and target != name and not name.startswith(target + "."):
                targets.add(target)
    return targets


GRAPH = {name: _imports(name) for name in MODULES}


def _room(name: str) -> tuple[str, str] | None:
    """(package, room) of a module, or None for a package's own ``__init__``."""
    parts = name.split(".")
    if len(parts) < 2:
        return None
    package, room = parts[0], parts[1]
    old_paths = ENV_OLD_PATHS if package == "jerkadm_env" else AGENT_OLD_PATHS
    return package, old_paths.get(room, room)


def test_every_module_is_in_a_room():
    layers = {"jerkadm_env": ENV_LAYERS, "agents": AGENT_LAYERS}
    strays = [name for name in MODULES if (room := _room(name)) and room[1] not in layers[room[0]]]
    assert not strays, f"modules outside the rooms of docs/architecture.md: {strays}"


def test_no_import_cycles():
    """Depth-first search over the whole graph; a back edge is a cycle."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(name: str) -> None:
        state[name] = 1
        stack.append(name)
        for target in sorted(GRAPH[name]):
            if state.get(target) == 1:
                cycles.append(stack[stack.index(target) :] + [target])
            elif target not in state:
                visit(target)
        stack.pop()
        state[name] = 2

    for name in sorted(GRAPH):
        if name not in state:
            visit(name)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_arrows_point_down():
    upward = []
    for name, targets in GRAPH.items():
        source = _room(name)
        for target in targets:
            if target.split(".")[0] == "agents" and name.split(".")[0] == "jerkadm_env":
                upward.append(f"{name} -> {target} (jerkadm_env never imports agents)")
                continue
            dest = _room(target)
            if source is None or dest is None or source[0] != dest[0]:
                continue  # a package's __init__, or agents using jerkadm_env
            layers = ENV_LAYERS if source[0] == "jerkadm_env" else AGENT_LAYERS
            if source[1] == dest[1]:
                continue
            if layers[dest[1]] > layers[source[1]]:
                upward.append(f"{name} -> {target} ({source[1]} is below {dest[1]})")
            elif source[0] == "jerkadm_env" and source[1] in ENV_ALLOWED and dest[1] not in ENV_ALLOWED[source[1]]:
                upward.append(f"{name} -> {target} ({source[1]} may import only {sorted(ENV_ALLOWED[source[1]])})")
    assert not upward, "imports against the layers:\n" + "\n".join(sorted(upward))


def test_the_graph_sees_the_imports():
    """The walker itself: a known arrow of each kind is found (relative, absolute, in a function)."""
    assert "jerkadm_env.control.admittance" in GRAPH["jerkadm_env.control.analysis"]
    assert "jerkadm_env.control.compiled" in GRAPH["jerkadm_env.control.admittance"]  # inside __init__
    assert "jerkadm_env.loop.window" in GRAPH["jerkadm_env.tasks.experiment"]


LIGHT = ("gymnasium", "mujoco", "torch", "numba", "stable_baselines3", "optuna")


@pytest.mark.parametrize("module", ["jerkadm_env.control", "jerkadm_env.controller", "jerkadm_env.control.analysis"])
def test_the_controller_imports_light(module):
    """Importing the controller (and its old path) loads none of the heavy packages."""
    code = f"import sys, {module}; print(','.join(m for m in {LIGHT!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "", f"import {module} loaded {out.stdout.strip()}"


def test_registering_the_ids_is_cheap():
    """``import jerkadm_env`` registers every id, with string entry points: no MuJoCo, no torch."""
    code = (
        "import sys, jerkadm_env, gymnasium as gym\n"
        "from jerkadm_env.envs import ENV_IDS, MO_ENV_IDS\n"
        "assert all(i in gym.registry for i in (*ENV_IDS, *MO_ENV_IDS))\n"
        "assert all(isinstance(gym.registry[i].entry_point, str) for i in (*ENV_IDS, *MO_ENV_IDS))\n"
        f"print(','.join(m for m in {LIGHT[1:]!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "", f"registering loaded {out.stdout.strip()}"


#: The old import paths that users, configs and the README rely on (docs/architecture.md, "Old
#: paths"), each with a name it must still give.
OLD_PATHS = [
    ("jerkadm_env.controller", "JerkLimitedAdmittance"),
    ("jerkadm_env.controller", "LimiterParams"),
    ("jerkadm_env.controller", "TABLE1_J"),
    ("jerkadm_env.controller", "step_reference"),
    ("jerkadm_env.envs", "JerkAdmittanceTuningEnv"),
    ("jerkadm_env.envs", "EVAL_SEEDS"),
    ("jerkadm_env.envs", "ENV_IDS"),
    ("jerkadm_env.envs.tuning_env", "JerkAdmittanceTuningEnv"),
    ("jerkadm_env.envs.vector_env", "JerkAdmittanceTuningVecEnv"),
    ("jerkadm_env.envs.mo", "MOJerkAdmittanceTuningEnv"),
    ("agents.cli", "main"),
    ("agents.integrity", "load_shipped"),
    ("agents.integrity", "write_manifest"),
]


@pytest.mark.parametrize(("module", "name"), OLD_PATHS)
def test_old_paths_still_import(module, name):
    import importlib

    assert getattr(importlib.import_module(module), name) is not None


def test_old_paths_give_the_same_objects():
    from agents.evaluation.evaluate import load_shipped
    from agents.integrity import load_shipped as old_load_shipped
    from jerkadm_env.control import JerkLimitedAdmittance
    from jerkadm_env.controller import JerkLimitedAdmittance as OldJerkLimitedAdmittance

    assert old_load_shipped is load_shipped
    assert OldJerkLimitedAdmittance is JerkLimitedAdmittance


def test_the_gym_entry_points_resolve():
    """The registered entry-point strings (and the console script's) name objects that exist."""
    import importlib

    import gymnasium as gym

    from jerkadm_env.envs import ENV_IDS, MO_ENV_IDS

    points = {gym.registry[i].entry_point for i in (*ENV_IDS, *MO_ENV_IDS)}
    points |= {gym.registry[i].vector_entry_point for i in ENV_IDS}
    points.add("agents.cli:main")
    for point in points:
        module, _, name = point.partition(":")
        assert callable(getattr(importlib.import_module(module), name)), point


#: The one module allowed to read Optuna's private parts (a study's storage, a trial's storage id).
OPTUNA_ADAPTER = "agents.search.storage"
#: Attribute names of Python and numpy that start with an underscore and are public by convention.
#: MuJoCo's ``_address`` is its bindings' pointer to the C struct, the way its own rollout code hands
#: MjModel/MjData to compiled code.
PUBLIC_UNDERSCORED = {"_asdict", "_replace", "_fields", "_make", "_value_", "_name_", "_missing_", "_address"}


def _private_uses(name: str) -> list[str]:
    """Where module ``name`` imports another module's ``_name`` or reads another object's ``_attr``.

    ``self._x`` and ``cls._x`` are the object's own; ``super()._x()`` is an override calling its
    parent. Everything else that reads ``<expr>._x`` reaches into another object.
    """
    path, _ = MODULES[name]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            found += [
                f"line {node.lineno}: from {node.module} import {a.name}"
                for a in node.names
                if a.name.startswith("_") and not a.name.startswith("__")
            ]
        elif isinstance(node, ast.Attribute):
            attr = node.attr
            if not attr.startswith("_") or attr.startswith("__") or attr in PUBLIC_UNDERSCORED:
                continue
            owner = node.value
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            if isinstance(owner, ast.Call) and isinstance(owner.func, ast.Name) and owner.func.id == "super":
                continue
            if name == OPTUNA_ADAPTER and attr in ("_storage", "_trial_id"):
                continue
            found.append(f"line {node.lineno}: {ast.unparse(node)}")
    return found


def test_private_stays_private():
    """No module imports another's ``_name`` or reads another object's ``_attr`` (Optuna's
    ``_storage``/``_trial_id`` only in its adapter module)."""
    uses = {name: hits for name in MODULES if (hits := _private_uses(name))}
    assert not uses, f"private names used from outside their object: {uses}"


def test_the_check_sees_private_uses(tmp_path, monkeypatch):
    """The privacy check flags what it is for: a foreign ``_attr`` and an imported ``_name``."""
    path = tmp_path / "probe.py"
    path.write_text("from jerkadm_env.control import _hidden\n\ndef f(env):\n    return env._exp, self._own\n")
    monkeypatch.setitem(MODULES, "probe", (path, False))
    hits = _private_uses("probe")
    assert any("_hidden" in h for h in hits) and any("env._exp" in h for h in hits)
    assert not any("self._own" in h for h in hits)
