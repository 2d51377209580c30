"""The tuners shipped under models/: loaded only through their hashes, and better than hand tuning.

The behaviour test plays VALIDATION_SEEDS, never the EVAL_SEEDS the README's tables report."""

from __future__ import annotations

import os

import numpy as np
import pytest
import yaml

from agents.evaluation.evaluate import run_episode
from agents.evaluation.policies import Table1
from agents.training.integrity import MANIFEST_NAME, read_manifest
from agents.training.runs import load_shipped
from jerkadm_env.envs import VALIDATION_SEEDS
from jerkadm_env.envs.tuning_env import DEFAULT_DECISION_DELAY

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")
#: the PoleContact tuner and its first stage, the PPO general (Mixed-v0) one, Circle6D's own, and the general
#: one distilled from them
SHIPPED = ("pole", "pole_base", "mixed", "circle", "general")


@pytest.mark.parametrize("name", SHIPPED)
def test_each_shipped_model_has_its_record_and_the_current_contract(name):
    path = os.path.join(MODELS, name)
    manifest = read_manifest(os.path.join(path, MANIFEST_NAME))
    assert {"config.yaml", "model.zip", "vecnormalize.pkl"} <= set(manifest)
    assert any(f.startswith("best_fixed_") for f in manifest)
    with open(os.path.join(path, "config.yaml")) as fh:
        cfg = yaml.safe_load(fh)
    assert cfg["obs_layout"]["decision_delay"] == DEFAULT_DECISION_DELAY
    assert os.path.getsize(os.path.join(path, "model.zip")) < 5 * 2**20  # a few MB at most


def test_the_shipped_pole_tuner_beats_table1_on_validation_seeds():
    """On two held-out validation seeds the shipped PoleContact tuner ends above Table 1."""
    tuner = load_shipped(os.path.join(MODELS, "pole"), name="shipped")
    for seed in VALIDATION_SEEDS[:2]:
        mine = run_episode(tuner, tuner.env_id, seed).values["return"]
        hand = run_episode(Table1(), tuner.env_id, seed).values["return"]
        assert np.isfinite(mine) and mine > hand, (seed, mine, hand)


@pytest.mark.parametrize("name", ("mixed", "general"))
def test_the_shipped_general_tuners_beat_table1_in_hand_guiding(name):
    """Over four held-out validation seeds of hand guiding (Exp I) each shipped Mixed-v0 tuner's mean
    return is above Table 1's (on the first seed alone the PPO one is 0.9 below: episode by episode
    it wins 18 of the 20 EVAL seeds, results/shipped_mixed.json)."""
    tuner = load_shipped(os.path.join(MODELS, name), name="shipped")
    assert tuner.env_id == "jerkadm/Mixed-v0"
    seeds = VALIDATION_SEEDS[:4]
    mine = [run_episode(tuner, "jerkadm/HandGuide-v0", seed).values["return"] for seed in seeds]
    hand = [run_episode(Table1(), "jerkadm/HandGuide-v0", seed).values["return"] for seed in seeds]
    assert np.all(np.isfinite(mine)) and np.mean(mine) > np.mean(hand), (mine, hand)


def test_the_distilled_general_tuner_beats_table1_on_the_pole_and_names_its_teachers():
    """On two held-out validation seeds of pole contact (Exp II) the distilled general tuner ends above
    Table 1, as the pole's own tuner does; its record names each teacher with its model's hash."""
    import json

    path = os.path.join(MODELS, "general")
    tuner = load_shipped(path, name="shipped")
    assert tuner.env_id == "jerkadm/Mixed-v0"
    for seed in VALIDATION_SEEDS[:2]:
        mine = run_episode(tuner, "jerkadm/PoleContact-v0", seed).values["return"]
        hand = run_episode(Table1(), "jerkadm/PoleContact-v0", seed).values["return"]
        assert np.isfinite(mine) and mine > hand, (seed, mine, hand)
    with open(os.path.join(path, "distill.json")) as fh:
        teachers = json.load(fh)["teachers"]
    assert sorted(teachers) == ["jerkadm/Circle6D-v0", "jerkadm/HandGuide-v0", "jerkadm/PoleContact-v0"]
    shipped = {read_manifest(os.path.join(MODELS, name, MANIFEST_NAME))["model.zip"]: name for name in SHIPPED}
    for env_id, record in teachers.items():  # each teacher is a shipped model, the one that was distilled
        assert record["model_sha256"] in shipped, (env_id, record)
    # the pole's teacher was models/pole when it was distilled; it ships as the first stage now
    assert shipped[teachers["jerkadm/PoleContact-v0"]["model_sha256"]] == "pole_base"


def _ship_results():
    """scripts/ship_results.py, imported from its file (scripts/ is no package)."""
    import importlib.util

    path = os.path.join(os.path.dirname(MODELS), "scripts", "ship_results.py")
    spec = importlib.util.spec_from_file_location("ship_results", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _paired(versus: str, mean: float, lo: float, hi: float) -> dict:
    env = "jerkadm/PoleContact-v0"
    return {"env": env, "versus": versus, "mean_difference": mean, "lo": lo, "hi": hi}


def test_the_retrain_check_finds_a_mean_outside_the_shipped_interval(tmp_path):
    """ship_results.py check: a retrained seed's mean inside the shipped seed's interval passes, one outside it is named."""
    ship = _ship_results()
    env = "jerkadm/PoleContact-v0"

    def seed(s, *paired, nominal=()):
        return {"seed": s, "eval": {env: {"paired": list(paired)}}, "nominal": {"paired": list(nominal)}}

    doc = {
        "seeds": [
            seed(0, _paired("BestFixed", 6.0, 2.0, 10.0), nominal=[_paired("BestFixed", 14.0, 13.0, 15.0)]),
            seed(1, _paired("BestFixed", 9.9, 0.0, 1.0), nominal=[_paired("BestFixed", 12.9, 0.0, 1.0)]),
        ]
    }
    path = tmp_path / "study.json"
    path.write_text(__import__("json").dumps(doc))
    rows = {(r["setting"], r["versus"]): r for r in ship.within_shipped(str(path))}
    assert rows[("randomised", "BestFixed")]["inside"]  # 9.9 in [2, 10]: its own interval plays no part
    assert not rows[("nominal", "BestFixed")]["inside"]  # 12.9 below [13, 15]
    assert ship.main(["check", str(path)]) == 1


def test_the_retrained_seeds_lie_inside_the_shipped_seeds_intervals_on_the_randomised_eval_table():
    """The first stage's record (results/shipped_pole.json, models/pole_base): seeds 1 and 2 retrained with its config land inside
    seed 0's 95 % intervals against every baseline on the randomised EVAL seeds. (On the nominal
    setting, whose intervals hold episode noise only, seed 2 lies below them: the README says so.)"""
    ship = _ship_results()
    record = os.path.join(os.path.dirname(MODELS), "results", "shipped_pole.json")
    rows = [r for r in ship.within_shipped(record) if r["setting"] == "randomised"]
    assert {r["seed"] for r in rows} == {1, 2}
    assert all(r["inside"] for r in rows), [r for r in rows if not r["inside"]]
