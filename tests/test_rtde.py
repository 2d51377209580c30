"""The robot backend against the real ur-rtde package: it imports, and it fails fast where no robot listens.

The only address contacted is 127.0.0.1, where nothing listens on the RTDE
port 30004; each connection attempt runs in a child process under a timeout,
so that it cannot hang the suite.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from jerkadm_env.robots.rtde.plant import ROBOT_EXTRA, RTDE_PORT, MissingRobotExtra, import_ur_rtde

#: A refused connection takes milliseconds; this bounds a hang, s.
CONNECT_TIMEOUT = 60
LOCALHOST = "127.0.0.1"

#: The calls RTDEPlant makes on each interface.
CONTROL_CALLS = (
    "speedJ",
    "speedStop",
    "initPeriod",
    "waitPeriod",
    "setWatchdog",
    "kickWatchdog",
    "stopScript",
    "disconnect",
    "isConnected",
    "isProgramRunning",
    "getTCPOffset",
    "getFreedriveStatus",
    "isJointsWithinSafetyLimits",
)
RECEIVE_CALLS = (
    "getActualQ",
    "getActualQd",
    "getActualCurrent",
    "getTargetQd",
    "isProtectiveStopped",
    "isEmergencyStopped",
    "getSafetyMode",
    "getRobotMode",
    "getTargetSpeedFraction",
    "getTimestamp",
    "getPayload",
    "getPayloadCog",
    "isConnected",
    "disconnect",
)


def test_real_ur_rtde_imports_and_has_the_calls_the_backend_uses():
    pytest.importorskip("rtde_control", reason=f"ur-rtde is not installed ({ROBOT_EXTRA})")
    rtde_control, rtde_receive = import_ur_rtde()
    for name in CONTROL_CALLS:
        assert callable(getattr(rtde_control.RTDEControlInterface, name)), name
    for name in RECEIVE_CALLS:
        assert callable(getattr(rtde_receive.RTDEReceiveInterface, name)), name


def test_the_simulated_robot_has_every_call_the_backend_uses():
    """The double answers each call RTDEPlant makes, under the real ur_rtde name (the lists above)."""
    from jerkadm_env.robots.rtde.double import _Control, _Receive

    for name in CONTROL_CALLS:
        assert callable(getattr(_Control, name, None)), name
    for name in RECEIVE_CALLS:
        assert callable(getattr(_Receive, name, None)), name


def test_real_ur_rtde_takes_rt_priority():
    pytest.importorskip("rtde_control", reason=f"ur-rtde is not installed ({ROBOT_EXTRA})")
    rtde_control, rtde_receive = import_ur_rtde()
    for cls in (rtde_control.RTDEControlInterface, rtde_receive.RTDEReceiveInterface):
        assert "rt_priority" in (cls.__init__.__doc__ or ""), cls


def test_without_ur_rtde_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "rtde_control", None)  # import rtde_control now raises ImportError
    with pytest.raises(MissingRobotExtra, match=r'pip install "jerkadm\[robot\]"'):
        import_ur_rtde()


def test_rtdeplant_against_localhost_fails_fast_naming_host_and_port():
    """Asserts: RobotConnectionError (a ConnectionError) whose message names 127.0.0.1:30004, within the timeout."""
    pytest.importorskip("rtde_control", reason=f"ur-rtde is not installed ({ROBOT_EXTRA})")
    code = (
        "from jerkadm_env.robots.rtde.plant import RTDEPlant, RobotConnectionError\n"
        "try:\n"
        f"    RTDEPlant({LOCALHOST!r})\n"
        "except RobotConnectionError as exc:\n"
        "    assert isinstance(exc, ConnectionError)\n"
        "    print('ERROR:', exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=CONNECT_TIMEOUT)
    assert out.returncode == 0, out.stderr
    assert f"ERROR: could not connect to the UR robot at {LOCALHOST}:{RTDE_PORT} (RTDE)" in out.stdout


def test_cli_deploy_against_localhost_is_one_line_and_exit_2():
    pytest.importorskip("rtde_control", reason=f"ur-rtde is not installed ({ROBOT_EXTRA})")
    out = subprocess.run(
        [sys.executable, "-m", "agents.cli", "deploy", "--host", LOCALHOST, "--params", "table1", "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=CONNECT_TIMEOUT,
    )
    assert out.returncode == 2
    line = [ln for ln in out.stderr.splitlines() if ln.startswith("jerkadm deploy: error:")]
    assert line and f"{LOCALHOST}:{RTDE_PORT}" in line[0]
