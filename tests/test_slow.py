"""Longer checks, left out of the default run: ``python -m pytest -m slow``."""

from __future__ import annotations

import json

import pytest

from jerkadm_env.paper.reproduce import reproduce

pytestmark = pytest.mark.slow

#: The claim left open in the README (ratio 0.59 against the 0.5 threshold).
KNOWN_NOT_REPRODUCED = {"exp1.B.f_hat_c"}


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_reproduce_verdicts_do_not_depend_on_the_noise_seed(tmp_path, seed):
    doc = reproduce(str(tmp_path), seed=seed, verbose=False)
    failing = {c["id"] for c in doc["claims"] if not c["holds"]}
    assert failing == KNOWN_NOT_REPRODUCED
    assert json.loads((tmp_path / "claims.json").read_text())["seed"] == seed
    for name in ("fig6.png", "fig8_exp1.png", "fig9_exp2.png", "fig10_exp3.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_quickstart_end_to_end(tmp_path):
    from agents.cli.quickstart import quickstart

    summary = quickstart(str(tmp_path / "qs"), timesteps=1024, episodes=3)
    policies = [r["policy"] for r in summary["summary"]]
    assert policies == ["PPO tuner", "BestFixed", "Table1", "SimpleJerk", "Linear"]
    assert (tmp_path / "qs" / "evaluation" / "summary.md").exists()
    again = quickstart(str(tmp_path / "qs"), timesteps=1024, episodes=3)  # a rerun searches again
    # one search process: the same trials again (a resumed study would count the old ones too)
    assert again["best_fixed_env_steps"] == summary["best_fixed_env_steps"] >= 1024
