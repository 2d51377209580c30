"""A user's mistakes on the command line end as one line on stderr and exit code 2."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from agents import cli
from agents.common.errors import USAGE_EXIT, UsageError

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_cli(capsys, *argv: str) -> tuple[int, str]:
    """Exit code and stderr of ``jerkadm argv`` run in this process."""
    code = cli.main(list(argv))
    return code, capsys.readouterr().err


def assert_one_line_error(code: int, err: str, prog: str, *fragments: str) -> None:
    assert code == USAGE_EXIT
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{prog}: error: "), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], err


def write_config(tmp_path, text: str) -> str:
    path = tmp_path / "cfg.yaml"
    path.write_text(text)
    return str(path)


def test_misspelled_yaml_key(capsys, tmp_path):
    cfg = write_config(tmp_path, "env_id: jerkadm/PoleContact-v0\ntotl_timesteps: 100\n")
    code, err = run_cli(capsys, "train", "--config", cfg)
    assert_one_line_error(code, err, "jerkadm train", "unknown config key(s) ['totl_timesteps']", "total_timesteps")


def test_config_file_that_does_not_exist(capsys, tmp_path):
    code, err = run_cli(capsys, "train", "--config", str(tmp_path / "nope.yaml"))
    assert_one_line_error(code, err, "jerkadm train", "config file not found", "nope.yaml")


def test_config_that_is_not_yaml(capsys, tmp_path):
    cfg = write_config(tmp_path, "env_id: [unclosed\n")
    code, err = run_cli(capsys, "train", "--config", cfg)
    assert_one_line_error(code, err, "jerkadm train", "is not valid YAML")


def test_algo_kwargs_typo(capsys, tmp_path):
    cfg = write_config(tmp_path, "env_id: jerkadm/PoleContact-v0\nalgo_kwargs: {n_step: 64}\n")
    code, err = run_cli(capsys, "train", "--config", cfg)
    assert_one_line_error(code, err, "jerkadm train", "['n_step']", "PPO", "n_steps")


def test_evaluate_run_that_does_not_exist(capsys, tmp_path):
    code, err = run_cli(capsys, "evaluate", "--run", str(tmp_path / "runs" / "missing"))
    assert_one_line_error(code, err, "jerkadm evaluate", "run directory not found", "missing")


def test_evaluate_best_fixed_file_that_does_not_exist(capsys, tmp_path):
    code, err = run_cli(capsys, "evaluate", "--best-fixed", str(tmp_path / "bf.json"))
    assert_one_line_error(code, err, "jerkadm evaluate", "--best-fixed file not found", "bf.json")


def test_evaluate_directory_that_is_not_a_run(capsys, tmp_path):
    code, err = run_cli(capsys, "evaluate", "--run", str(tmp_path))
    assert_one_line_error(code, err, "jerkadm evaluate", "is not a training run", "config.yaml", "model.zip")


def test_evaluate_env_kwargs_that_are_not_json(capsys):
    code, err = run_cli(capsys, "evaluate", "--env-kwargs", "{deadtime: 1}")
    assert_one_line_error(code, err, "jerkadm evaluate", "--env-kwargs: not valid JSON")


@pytest.mark.parametrize(
    "argv, prog",
    [
        (["tune-fixed", "--env", "jerkadm/Nope-v0"], "jerkadm tune-fixed"),
        (["evaluate", "--env", "jerkadm/Nope-v0"], "jerkadm evaluate"),
    ],
)
def test_unknown_env_id(capsys, argv, prog):
    code, err = run_cli(capsys, *argv)
    assert_one_line_error(code, err, prog, "unknown env id 'jerkadm/Nope-v0'", "jerkadm/PoleContact-v0")


def test_unknown_env_id_in_a_config(capsys, tmp_path):
    cfg = write_config(tmp_path, "env_id: jerkadm/Nope-v0\n")
    code, err = run_cli(capsys, "train", "--config", cfg)
    assert_one_line_error(code, err, "jerkadm train", "unknown env id 'jerkadm/Nope-v0'")


def test_postgresql_storage_without_a_driver(capsys, monkeypatch, tmp_path):
    # None in sys.modules makes the import fail, whether or not a driver is installed
    monkeypatch.setitem(sys.modules, "psycopg", None)
    monkeypatch.setitem(sys.modules, "psycopg2", None)
    code, err = run_cli(
        capsys,
        "tune-fixed",
        "--storage",
        "postgresql://user:secret@localhost/jerkadm",
        "--out",
        str(tmp_path / "bf.json"),
    )
    assert_one_line_error(
        code, err, "jerkadm tune-fixed", "needs the database driver", 'pip install "jerkadm[distributed]"'
    )
    assert "secret" not in err  # the password is not echoed
    assert not (tmp_path / "bf.json").exists()


def test_storage_that_is_not_a_url(capsys):
    code, err = run_cli(capsys, "tune-fixed", "--storage", "not a url")
    assert_one_line_error(code, err, "jerkadm tune-fixed", "is not a database URL")


def test_env_kwargs_the_env_rejects_are_reported_before_any_worker(tmp_path):
    """The headline case: ``deadtime: -0.004`` with 2 SubprocVecEnv workers, run as a real process."""
    cfg = write_config(
        tmp_path,
        f"env_id: jerkadm/PoleContact-v0\nn_envs: 2\nenv_kwargs: {{deadtime: -0.004}}\nruns_dir: {tmp_path / 'runs'}\n",
    )
    out = subprocess.run(
        [sys.executable, "-m", "agents.cli", "train", "--config", cfg],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert_one_line_error(out.returncode, out.stderr, "jerkadm train", "deadtime must be finite and >= 0 s, got -0.004")
    assert "ConnectionResetError" not in out.stderr
    assert not (tmp_path / "runs").exists()  # no run directory, no worker


def test_env_kwarg_the_env_does_not_take(capsys, tmp_path):
    cfg = write_config(tmp_path, "env_id: jerkadm/PoleContact-v0\nenv_kwargs: {deadtme: 0.006}\n")
    code, err = run_cli(capsys, "train", "--config", cfg)
    assert_one_line_error(code, err, "jerkadm train", "takes no env kwarg(s) ['deadtme']", "'deadtime'")


def test_bad_argument_is_one_line(capsys):
    code, err = run_cli(capsys, "tune-fixed", "--budget", "0")
    assert_one_line_error(code, err, "jerkadm tune-fixed", "--budget", "must be >= 1", "jerkadm tune-fixed --help")


def test_unknown_subcommand(capsys):
    code, err = run_cli(capsys, "trian")
    assert_one_line_error(code, err, "jerkadm", "invalid choice: 'trian'")


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_the_traceback(tmp_path, where):
    missing = ["train", "--config", str(tmp_path / "nope.yaml")]
    argv = ["--debug", *missing] if where == "before" else [*missing, "--debug"]
    with pytest.raises(UsageError, match="config file not found"):
        cli.main(argv)
