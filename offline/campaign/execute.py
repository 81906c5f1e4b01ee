"""Run a campaign's unfinished cases on Dask, one case per task, streaming rows to the store.

The cluster is a ``LocalCluster`` over this machine's cores (worker processes of one thread
each; every socket, the HTTP servers' too, on 127.0.0.1) unless a scheduler address is given.
At most as many cases are in flight as the cluster has threads. Each task logs a Dask event
when it starts executing on its worker; a case with no result ``time_limit_s`` after that (on
this process's clock) is recorded as ``timeout``, cancelled, and its worker restarted by its
nanny (a hung case cannot be stopped inside a worker's thread). Time spent queued (a worker
restarting, none joined yet) never counts. A case whose task fails outright (a worker lost) is
an ``error`` row with the traceback. Every row is written the moment it arrives.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from distributed import Client, Future, LocalCluster, get_worker, wait

from fwid.offline.campaign.case import Row, Runner, input_columns, run_case
from fwid.offline.campaign.sampling import CampaignCase, case
from fwid.offline.campaign.spec import Campaign
from fwid.offline.campaign.store import ResultStore
from fwid.offline.grid import source_commit
from fwid.offline.progress import ProgressBar

POLL_S = 0.5
STARTED = "fwid-campaign-started"     # the Dask event topic of the cases' starts


def reproduce_command(file: str, case_id: int) -> str:
    return f"fwid-offline campaign {file} --case {case_id}"


@dataclass
class Invocation:
    cases_run: int
    cases_done: int
    cases_total: int
    wall_time_s: float
    threads: int
    scheduler: str
    commit: str          # the code the client ran ('+dirty': files differ from the commit)

    def as_dict(self) -> dict[str, object]:
        return dict(vars(self))


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int | None) -> Iterator[Client]:
    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    # A scratch directory of its own: in the shared /tmp/dask-scratch-space, another cluster's
    # clean-up removed this one's directories (seen: "Failed to remove ... scheduler-...").
    with tempfile.TemporaryDirectory(prefix="fwid-dask-") as scratch, \
            LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                         processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                         worker_dashboard_address="127.0.0.1:0",
                         local_directory=scratch) as cluster, \
            Client(cluster) as client:
        yield client


def _timeout_row(c: CampaignCase, command: str, limit: float, worker: str | None) -> Row:
    return {**input_columns(c, command), "status": "timeout", "verdict": "error",
            "worker": worker, "wall_time_s": limit,
            "error": f"no result within the time limit of {limit:g} s: cancelled, worker "
                     f"{worker or '(unknown)'} restarted"}


def _failed_row(c: CampaignCase, command: str, future: Future) -> Row:
    if future.status == "error":
        error = future.exception()
        text = "".join(traceback.format_exception(type(error), error, future.traceback()))
    else:
        text = f"the task was {future.status} (its worker or the scheduler went away)"
    return {**input_columns(c, command), "status": "error", "verdict": "error",
            "worker": None, "wall_time_s": None, "error": text}


def _reporting_start(runner: Runner, campaign: Campaign, c: CampaignCase, command: str) -> Row:
    """The task: log its start (for the time limit), then run the case."""
    get_worker().log_event(STARTED, c.case_id)
    return runner(campaign, c, command)


def _worker_of(client: Client, key: str) -> str | None:
    for address, keys in client.processing().items():
        if key in keys:
            return address
    return None


def run_campaign(campaign: Campaign, file: str, store: ResultStore, client: Client,
                 runner: Runner = run_case) -> Invocation:
    """Run every case of ``campaign`` not yet in ``store``; returns this invocation's figures."""
    total = campaign.case_count()
    todo = [i for i in range(total) if i not in store.done()]
    bar = ProgressBar(total, campaign.name, unit="cases")
    bar(total - len(todo), "resuming" if len(todo) < total else "")
    started = time.perf_counter()
    running: dict[Future, CampaignCase] = {}
    started_at: dict[int, float] = {}     # case id -> when its (latest) start was heard of

    def on_start(event: tuple[float, object]) -> None:
        started_at[int(event[1])] = time.perf_counter()  # type: ignore[call-overload]

    client.subscribe_topic(STARTED, on_start)
    pending = iter(todo)
    finished = total - len(todo)
    threads = 0

    def record(row: Row) -> None:
        nonlocal finished
        store.write(row)
        finished += 1
        bar(finished, f"case {row['case_id']} {row['verdict']}")

    while True:
        threads = max(sum(client.nthreads().values()), 1)
        while len(running) < threads and (case_id := next(pending, None)) is not None:
            c = case(campaign, case_id)
            command = reproduce_command(file, case_id)
            future = client.submit(_reporting_start, runner, campaign, c, command, pure=False,
                                   key=f"case-{case_id}-{time.time_ns()}")
            running[future] = c
        if not running:
            break
        with contextlib.suppress(TimeoutError):
            wait(list(running), timeout=POLL_S, return_when="FIRST_COMPLETED")
        now = time.perf_counter()
        for future, c in list(running.items()):
            command = reproduce_command(file, c.case_id)
            began = started_at.get(c.case_id)
            if future.status == "finished":
                record(future.result())
            elif future.status in ("error", "cancelled"):
                record(_failed_row(c, command, future))
            elif began is not None and now - began > campaign.time_limit_s:
                worker = _worker_of(client, future.key)
                future.cancel()
                if worker is not None:     # one that does not come back leaves fewer threads
                    client.restart_workers([worker], raise_for_error=False)
                record(_timeout_row(c, command, campaign.time_limit_s, worker))
            else:
                continue
            del running[future]
    client.unsubscribe_topic(STARTED)
    bar.finish()
    return Invocation(len(todo), finished, total, time.perf_counter() - started, threads,
                      client.scheduler.address if client.scheduler else "", source_commit())


def log_invocation(out: Path, invocation: Invocation) -> None:
    with (out / "invocations.jsonl").open("a", encoding="utf-8") as log:
        log.write(json.dumps(invocation.as_dict()) + "\n")
