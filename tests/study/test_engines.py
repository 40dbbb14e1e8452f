"""Engines: a study run on Dask (a LocalCluster on 127.0.0.1, or an existing scheduler) writes the same bytes
as the local process pool, even when a worker is killed mid-run; the errors a user can meet are one line."""

from __future__ import annotations

import os
import signal
import sys
import threading
from pathlib import Path

import pytest

from armcli.cli.app import invoke
from armcli.errors import ArmcliError, StudyError
from armcli.study import dask_engine
from armcli.study.runner import run_study
from armcli.study.spec import load_study

distributed = pytest.importorskip("distributed", reason="the dask extra is not installed")
dask_distributed = pytest.importorskip("dask.distributed")
dask = pytest.importorskip("dask")

STUDY = """
format_version = 1
name = "engines"
interfaces = ["keyboard", "joystick"]
tasks = [1]
trials = 2
time_limit_s = 30.0
[participants]
count = {count}
seed = 9
"""


def make_study(folder: Path, count: int = 2) -> Path:
    folder.mkdir(parents=True)
    (folder / "study.toml").write_text(STUDY.format(count=count))
    return folder


def session_bytes(folder: Path) -> dict[str, bytes]:
    root = folder / "sessions"
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def local_cluster(workers: int = 2):
    """A cluster that listens on this machine's loopback only, with no dashboard."""
    return distributed.LocalCluster(
        n_workers=workers, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, silence_logs=50
    )


@pytest.mark.slow
def test_a_dask_local_cluster_writes_the_same_bytes_as_the_local_pool(tmp_path):
    local, dask = make_study(tmp_path / "local"), make_study(tmp_path / "dask")
    run_study(load_study(local), workers=2)
    done = run_study(load_study(dask), workers=2, engine="dask")
    assert len(done) == 4
    assert session_bytes(dask) == session_bytes(local)
    assert run_study(load_study(dask), engine="dask") == []  # resumable: nothing is missing


def kill_the_first_busy_worker(watcher, killed: list, stop: threading.Event) -> None:
    """Poll the scheduler until a worker holds a session, then SIGKILL that worker's process."""
    while not stop.is_set():
        processing = watcher.processing()
        busy = [address for address, keys in processing.items() if keys]
        if busy:
            held = len(processing[busy[0]])  # counted before the kill: the scheduler then forgets the worker
            pid = watcher.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            killed.append((pid, held))
            return
        stop.wait(0.005)


@pytest.mark.slow
def test_a_worker_killed_mid_run_is_replaced_and_the_bytes_stay_the_same(tmp_path):
    local, dask = make_study(tmp_path / "local", count=6), make_study(tmp_path / "dask", count=6)
    run_study(load_study(local), workers=2)
    killed: list = []
    with local_cluster() as cluster, distributed.Client(cluster) as watcher:
        # A thread watches the scheduler, not the progress callback: that only runs when a session is
        # written, and a quick run could write every session before the first callback found a busy worker.
        stop = threading.Event()
        killer = threading.Thread(target=kill_the_first_busy_worker, args=(watcher, killed, stop), daemon=True)
        killer.start()
        try:
            done = run_study(load_study(dask), engine="dask", scheduler=cluster.scheduler_address)
        finally:
            stop.set()
            killer.join()
    assert killed and killed[0][1] >= 1  # a worker died while it held a session
    assert len(done) == 12
    assert session_bytes(dask) == session_bytes(local)
    assert not list((dask / "sessions").rglob(".*.tmp"))  # nothing half-written


def test_the_local_cluster_binds_loopback_only_and_has_no_dashboard(monkeypatch):
    seen = {}
    real = distributed.LocalCluster

    def spy(**options):
        seen.update(options)
        return real(**options)

    monkeypatch.setattr(distributed, "LocalCluster", spy)
    monkeypatch.setattr(dask_distributed, "LocalCluster", spy)
    with dask_engine.dask_client(1) as client:
        addresses = [client.scheduler.address, *client.scheduler_info()["workers"]]
        profiling = set(client.run(lambda: dask.config.get("distributed.worker.profile.enabled")).values())
    assert seen["host"] == "127.0.0.1" and seen["dashboard_address"] is None
    assert all(address.startswith("tcp://127.0.0.1:") for address in addresses)
    # The workers do not profile themselves (it slows sessions); the check can fail: Dask's default profiles.
    assert profiling == {False} and dask.config.get("distributed.worker.profile.enabled") is True


def test_the_scheduler_comes_from_the_option_or_the_environment(monkeypatch):
    monkeypatch.delenv(dask_engine.SCHEDULER_VARIABLE, raising=False)
    assert dask_engine.scheduler_address(None) is None
    monkeypatch.setenv(dask_engine.SCHEDULER_VARIABLE, "tcp://127.0.0.1:8786")
    assert dask_engine.scheduler_address(None) == "tcp://127.0.0.1:8786"
    assert dask_engine.scheduler_address("tcp://127.0.0.1:9000") == "tcp://127.0.0.1:9000"
    with pytest.raises(ArmcliError, match="tcp://HOST:PORT"):
        dask_engine.scheduler_address("cluster")


def test_an_unreachable_scheduler_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(dask_engine, "CONNECT_TIMEOUT", "1s")
    study = make_study(tmp_path / "s")
    with pytest.raises(StudyError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        run_study(load_study(study), engine="dask", scheduler="tcp://127.0.0.1:9")
    assert not (study / "sessions").exists() or not any((study / "sessions").rglob("*.json"))


def test_engine_errors_are_one_line(tmp_path, capsys, monkeypatch):
    study = make_study(tmp_path / "s")
    assert invoke(["study", "run", str(study), "--engine", "spark"]) == 2
    assert "--engine 'spark': choose one of local, dask" in capsys.readouterr().err
    assert invoke(["study", "run", str(study), "--scheduler", "tcp://127.0.0.1:8786"]) == 2
    assert "a scheduler is for --engine dask" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if the extra were not installed
    assert invoke(["study", "run", str(study), "--engine", "dask"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'armcli[dask]'" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_tasks_are_submitted_as_earlier_ones_finish():
    taken = []

    def items():
        for i in range(60):
            taken.append(i)
            yield f"task-{i}", -i

    with local_cluster(workers=1) as cluster, distributed.Client(cluster) as client:
        results = {}
        for key, value in dask_engine.stream(client, abs, items()):
            if not results:
                in_flight = len(taken)
            results[key] = value
    assert in_flight == 8  # the window (8 for one worker thread), not all 60
    assert results == {f"task-{i}": i for i in range(60)}


@pytest.mark.parametrize(
    "address",
    ["tcp://127.0.0.1", "http://127.0.0.1:8786", "ucx://127.0.0.1:8786", "tls://127.0.0.1:8786", "tcp://x:0",
     "tcp://x:99999", "inproc://x", "tcp://:8786"],
)  # fmt: skip
def test_a_malformed_scheduler_address_is_one_line(tmp_path, capsys, address):
    study = make_study(tmp_path / "s")
    assert invoke(["study", "run", str(study), "--engine", "dask", "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert "give the scheduler's address as tcp://HOST:PORT" in err and "Traceback" not in err


def test_a_scheduler_without_workers_is_one_line_not_a_wait(tmp_path, monkeypatch):
    pytest.importorskip("distributed", reason="the dask extra is not installed")
    from distributed import LocalCluster

    monkeypatch.setattr(dask_engine, "WORKERS_TIMEOUT_S", 1.0)
    study = make_study(tmp_path / "s")
    with LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None, silence_logs=40) as cluster:
        with pytest.raises(StudyError, match="has no workers"):
            run_study(load_study(study), engine="dask", scheduler=cluster.scheduler_address)
