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
    """The headline is the shipped tuner against every baseline (randomised and nominal), then a short
    run from scratch; a rerun replaces the previous one and gives the same headline."""
    from agents.cli.quickstart import SHIPPED, SHORT, quickstart

    summary = quickstart(str(tmp_path / "qs"), timesteps=1024, episodes=3)
    for part in ("shipped", "nominal"):
        policies = [r["policy"] for r in summary[part]["summary"]]
        assert policies == [SHIPPED, "BestFixed", "Table1", "SimpleJerk", "Linear"]
        assert (tmp_path / "qs" / part / "summary.md").exists()
    assert [r["versus"] for r in summary["short_run"]["paired"]] == ["Table1"]
    assert summary["short_run"]["paired"][0]["policy"] == SHORT
    again = quickstart(str(tmp_path / "qs"), timesteps=1024, episodes=3)
    assert again["shipped"]["paired"] == summary["shipped"]["paired"]


def test_the_dry_run_completes_its_9_s_with_the_shipped_general_tuner(tmp_path, capsys):
    """The README's rehearsal on the simulated robot (Exp I's hand on joint 0) with the shipped
    general tuner (distilled, models/general): 9 s without a stop, exit 0 (paced by a virtual clock,
    so that machine load cannot trip the cycle deadlines)."""
    import os

    import numpy as np

    from agents.cli import build_parser, deploy
    from jerkadm_env.robots.rtde.plant import VirtualClock

    models = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models", "general")
    log = tmp_path / "sim.npz"
    args = build_parser().parse_args(
        ["deploy", "--sim", "--joints", "0", "--policy", models, "--duration", "9", "--log", str(log)]
    )
    assert deploy.run(args, clock=VirtualClock()) == 0
    out = capsys.readouterr().out
    assert "trained on jerkadm/Mixed-v0" in out and "distilled (jerkadm distill) from jerkadm/PoleContact-v0" in out
    meta = json.loads(str(np.load(log)["meta"]))
    assert meta["status"] == "OK" and meta["exit_code"] == 0
    assert np.load(log)["q"].shape[0] == 9 * 500  # every tick of the 9 s
