"""The Dask engine: sessions run as tasks on a Dask distributed cluster, an existing one (``--scheduler
tcp://HOST:8786`` or ``ARMCLI_DASK_SCHEDULER``) or a LocalCluster of worker processes on this machine.

The only module that imports dask. The client reads every input (see :class:`~armcli.study.runner.SessionInputs`)
and writes every result, so workers need armcli installed but no access to the study's folder. Dask retries a
task whose worker was lost (up to ``distributed.scheduler.allowed-failures`` times, 3 by default); the result
of a task is the same bytes wherever it ran, so a retried or moved session changes nothing.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

from armcli.errors import ArmcliError, StudyError

#: Where ``--engine dask`` finds an existing cluster's scheduler when ``--scheduler`` is not given.
SCHEDULER_VARIABLE = "ARMCLI_DASK_SCHEDULER"
#: What to install when dask is missing.
INSTALL_HINT = "the dask engine needs the dask extra: pip install 'armcli[dask]'"
#: How long to try to reach an existing scheduler, and then for it to have a worker.
CONNECT_TIMEOUT = "10s"
WORKERS_TIMEOUT_S = 10.0


_ADDRESS = re.compile(r"(?:tcp://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9][A-Za-z0-9.\-]*):([0-9]{1,5})", re.ASCII)


def scheduler_address(given: str | None) -> str | None:
    """The scheduler to use: ``given``, else ``$ARMCLI_DASK_SCHEDULER``, else None (start a LocalCluster).
    An address is ``tcp://HOST:PORT`` (or ``HOST:PORT``): other protocols (tls, ucx, inproc) and a missing
    or impossible port are refused here, where Dask raised a traceback or waited."""
    address = given if given else os.environ.get(SCHEDULER_VARIABLE) or None
    if address is None:
        return None
    match = _ADDRESS.fullmatch(address.strip())
    if match is None or not 1 <= int(match.group(2)) <= 65535:
        raise ArmcliError(f"--scheduler {address[:80]!r}: give the scheduler's address as tcp://HOST:PORT")
    return f"tcp://{match.group(1)}:{int(match.group(2))}"


def _armcli_version() -> str:
    from armcli import __version__

    return __version__


def _ready() -> str:
    """On a worker: import what a session runs (armcli's session machinery, numpy, pymunk), so that the first
    tasks do not pay for it, as a forked local worker does not; returns armcli's version."""
    import armcli.sim.world  # noqa: F401  (pymunk)
    import armcli.study.build  # noqa: F401  (the session builder, and what it runs)

    return _armcli_version()


def local_cluster(workers: int):
    """armcli's LocalCluster: ``workers`` single-threaded worker processes on 127.0.0.1 only, no dashboard,
    and no statistical profiling (Dask samples every worker thread's stack 100 times a second, which cost
    sessions of small Python calls 5-7%: the pilot's study run on 2 workers took 9.1-9.3 s without it, 9.7-10.0
    s with it; nothing reads its profiles with the dashboard off)."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set({"distributed.worker.profile.enabled": False}):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,  # a session is one core's work; a process per core sidesteps the GIL
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )


@contextmanager
def dask_client(workers: int, scheduler: str | None = None) -> Iterator[object]:
    """A connected ``distributed.Client``: to ``scheduler`` if given, else to a new LocalCluster of
    ``workers`` single-threaded worker processes that listens on 127.0.0.1 only, with no dashboard.
    Everything it started is closed on the way out."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise ArmcliError(INSTALL_HINT) from None
    cluster = None
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # a lost worker is retried: the run reports it, not Dask's log
    try:
        if scheduler is None:
            cluster = local_cluster(workers)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as exc:
                raise StudyError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
            try:  # a scheduler with no workers would take the sessions and run none of them
                client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
            except (OSError, TimeoutError):
                client.close()
                raise StudyError(
                    f"the Dask scheduler at {scheduler} has no workers (waited {WORKERS_TIMEOUT_S:g} s): start some "
                    f"with dask worker {scheduler}"
                ) from None
        try:
            versions = set(client.run(_ready).values())
            mine = _armcli_version()
            if versions - {mine}:
                raise StudyError(
                    f"the Dask workers run armcli {', '.join(sorted(versions - {mine}))}, this is {mine}: "
                    "install the same armcli on every worker"
                )
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
        quiet.setLevel(level)


#: Tasks in flight per worker thread: enough to keep every worker busy, few enough that a run of 100,000
#: sessions neither builds them all at once on this machine nor floods the scheduler.
IN_FLIGHT_PER_THREAD = 4


def stream(client, function: Callable, items: Iterable[tuple[str, object]]) -> Iterator[tuple[str, object]]:
    """Run ``function(item)`` for every ``(key, item)`` as a task on the cluster and yield ``(key,
    result)`` as each finishes (in no particular order), keeping a bounded number of tasks in flight (items
    are taken from ``items`` only as earlier tasks finish). A task that fails raises its error here; a task
    that kept killing its workers raises a StudyError."""
    from dask.distributed import as_completed
    from distributed import KilledWorker
    from distributed.comm.core import CommClosedError

    threads = sum(client.nthreads().values()) or 1
    window = max(8, IN_FLIGHT_PER_THREAD * threads)
    source = iter(items)
    keys: dict = {}
    running = as_completed()

    def submit_next() -> None:
        for key, item in source:
            future = client.submit(function, item, key=key, pure=False)
            keys[future] = key
            running.add(future)
            return

    for _ in range(window):
        submit_next()
    try:
        for future in running:
            try:
                result = future.result()
            except KilledWorker as exc:
                raise StudyError(f"{keys[future]}: its Dask workers died every time it ran ({exc})") from None
            except (OSError, TimeoutError, CommClosedError) as exc:  # the scheduler went away mid-run
                raise StudyError(
                    f"lost the Dask scheduler while {keys[future]} ran ({type(exc).__name__}: {exc}); the sessions "
                    "filed so far are kept: run the command again to finish"
                ) from None
            yield keys.pop(future), result
            future.release()
            submit_next()
    finally:
        client.cancel(list(keys))
