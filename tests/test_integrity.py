"""Model files load only when their SHA-256 matches the record."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

from agents.evaluation.evaluate import load_run, load_shipped
from agents.training.integrity import (
    MANIFEST_NAME,
    MODEL_SUFFIXES,
    IntegrityError,
    file_sha256,
    load_verified,
    read_manifest,
    write_manifest,
)

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PAYLOAD = b"jerkadm model bytes"


@pytest.fixture()
def payload(tmp_path):
    path = tmp_path / "model.bin"
    path.write_bytes(PAYLOAD)
    return str(path)


def sha256sum(path: str) -> str:
    """The hash by coreutils' sha256sum, not by the code under test."""
    return subprocess.run(["sha256sum", path], capture_output=True, text=True, check=True).stdout.split()[0]


def test_match_returns_the_bytes(payload):
    assert load_verified(payload, sha256sum(payload)) == PAYLOAD
    assert load_verified(payload, sha256sum(payload).upper()) == PAYLOAD  # hex case does not matter


def test_mismatch_raises_and_names_both_hashes(payload):
    wrong = "0" * 64
    with pytest.raises(
        IntegrityError, match=f"model.bin: SHA-256 {sha256sum(payload)} does not match the recorded {wrong}"
    ):
        load_verified(payload, wrong)


def test_manifest_is_sha256sum_compatible(tmp_path, payload):
    path = write_manifest(str(tmp_path), ["model.bin"])
    assert os.path.basename(path) == MANIFEST_NAME
    check = subprocess.run(["sha256sum", "-c", MANIFEST_NAME], cwd=tmp_path, capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    assert read_manifest(path) == {"model.bin": sha256sum(payload)}
    (tmp_path / "bad").write_text("not a hash line\n")
    with pytest.raises(IntegrityError, match="bad:1: not a sha256sum line"):
        read_manifest(str(tmp_path / "bad"))


def test_a_recorded_run_loads_and_a_changed_one_does_not(tmp_path, tiny_run):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    record = read_manifest(write_manifest(str(run)))
    assert set(record) == {"config.yaml", "model.zip", "vecnormalize.pkl"}
    policy = load_run(str(run), sha256=record)
    obs = np.zeros(policy.model.observation_space.shape, dtype=np.float32)
    assert policy.predict(obs)[0].shape == (5,)

    with open(run / "vecnormalize.pkl", "ab") as fh:  # one byte appended to the pickle
        fh.write(b"\0")
    with pytest.raises(IntegrityError, match="vecnormalize.pkl: SHA-256 .* does not match"):
        load_run(str(run), sha256=record)
    del record["vecnormalize.pkl"]
    with pytest.raises(IntegrityError, match="vecnormalize.pkl has no recorded SHA-256"):
        load_run(str(run), sha256=record)


def test_load_shipped_needs_a_record(tmp_path, tiny_run):
    run = tmp_path / "shipped"
    shutil.copytree(tiny_run, run)
    with pytest.raises(IntegrityError, match="has no SHA256SUMS"):
        load_shipped(str(run))
    write_manifest(str(run))
    assert load_shipped(str(run), name="shipped").name == "shipped"


def test_every_model_file_in_the_repository_has_a_matching_record():
    """A pickle committed to the repository is loadable only through its recorded SHA-256."""
    listed = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip("not a git checkout")
    for rel in listed.stdout.splitlines():
        if not rel.endswith(MODEL_SUFFIXES):
            continue
        manifest = os.path.join(REPO, os.path.dirname(rel), MANIFEST_NAME)
        assert os.path.isfile(manifest), f"{rel} is shipped without a {MANIFEST_NAME} beside it"
        record = read_manifest(manifest)
        assert record.get(os.path.basename(rel)) == file_sha256(os.path.join(REPO, rel)), (
            f"{rel}: hash not recorded or stale"
        )


def _listening_inodes() -> set[str]:
    """Socket inodes of TCP sockets in LISTEN state and bound UDP sockets, from /proc/net."""
    found = set()
    for table in ("tcp", "tcp6", "udp", "udp6"):
        path = f"/proc/net/{table}"
        if not os.path.exists(path):
            continue
        with open(path) as fh:
            for line in fh.readlines()[1:]:
                fields = line.split()
                if table.startswith("udp") or fields[3] == "0A":  # 0A: TCP_LISTEN
                    found.add(fields[9])
    return found


def _socket_inodes_of_tree(pid: int) -> set[str]:
    """Socket inodes open in ``pid`` and its descendants."""
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        try:
            for fd in os.listdir(f"/proc/{p}/fd"):
                link = os.readlink(f"/proc/{p}/fd/{fd}")
                if link.startswith("socket:["):
                    found.add(link[len("socket:[") : -1])
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as fh:
                    todo += [int(c) for c in fh.read().split()]
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue  # a process that ended meanwhile
    return found


@pytest.mark.skipif(not os.path.exists("/proc/net/tcp"), reason="needs Linux /proc")
def test_training_with_worker_processes_opens_no_network_port(tmp_path):
    """The README's claim: jerkadm opens no listening port (SubprocVecEnv workers included)."""
    import threading
    import time

    from agents.training.train import TrainConfig, train

    cfg = TrainConfig(
        n_envs=2,
        vec_env="subproc",  # the worker processes the claim is about (each starts in about a second)
        total_timesteps=256,
        algo_kwargs={"n_steps": 128, "batch_size": 64},
        eval_freq=128,
        n_eval_episodes=1,
        progress_bar=False,
        runs_dir=str(tmp_path),
        name="ports",
    )
    worker = threading.Thread(target=train, args=(cfg,), kwargs={"verbose": 0})
    worker.start()
    seen, checks = set(), 0
    while worker.is_alive():
        seen |= _socket_inodes_of_tree(os.getpid()) & _listening_inodes()
        checks += 1
        time.sleep(0.05)
    worker.join()
    assert checks > 10 and (tmp_path / "ports" / "model.zip").exists()
    assert not seen, f"listening sockets: {seen}"
