"""The command line runs and the demo shows the limits acting."""

from agents import cli
from jerkadm_env.control.admittance import LimiterParams


def test_demo_command_runs_and_limits_hold(capsys):
    assert cli.main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "proposed" in out and "simple" in out and "linear" in out


def test_demo_results_respect_table1_limits():
    from jerkadm_env.paper import demo

    lim = LimiterParams.table1()
    for r in (demo.run_push(v) for v in ("proposed", "simple")):
        assert r.max_velocity <= float(lim.V) + 1e-9
        assert r.max_acceleration <= float(lim.A) + 1e-9
        assert r.max_jerk <= float(lim.J) + 1e-6
    linear = demo.run_push("linear")
    assert linear.max_velocity > float(lim.V)  # plain admittance is unlimited
