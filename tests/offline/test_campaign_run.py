"""Campaigns on Dask: a killed run resumes, errors and hangs are rows, and a scheduler with two
workers over TCP on 127.0.0.1 gives the rows of the in-process runs (issue 15).

The cases are tiny (a 1.5 s straight line and a 2 s step steer, about 0.5 s each) so that the
processes' start-up, not the simulation, is most of the time here.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from distributed import Client

from fwid.offline.campaign import case as campaign_case
from fwid.offline.campaign import cli as campaign_cli
from fwid.offline.campaign import sampling
from fwid.offline.campaign.execute import connect, reproduce_command, run_campaign
from fwid.offline.campaign.spec import load_campaign
from fwid.offline.campaign.store import ResultStore

BIN = Path(sys.executable).parent
VOLATILE = ("wall_time_s", "worker")
MANOEUVRES = {
    "line.yaml": """\
        kind: straight_line
        description: Straight line, 1.5 s
        entry_speed_kph: 40.0
        settle_time: 0.5
        throttle: hold
        run_time: 1.0
        """,
    "step.yaml": """\
        kind: step_steer
        description: Step steer, 2 s
        entry_speed_kph: 60.0
        direction: left
        settle_time: 0.5
        throttle: hold
        amplitude_deg: 60.0
        steer_rate_dps: 500.0
        run_time: 1.5
        """,
}
CAMPAIGN = """\
    name: tiny
    seed: 11
    samples: 1
    time_limit_s: 120.0
    manoeuvres:
      - name: {line}
      - name: {step}
    directions: [left]
    parameters:
      friction_scale: {{dist: grid, values: [1.0, 0.7]}}
      mass_scale: {{dist: uniform, low: 0.9, high: 1.2}}
      sensor_noise_scale: {{dist: normal, mean: 1.0, std: 0.5, low: 0.0, high: 3.0}}
    """


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """(campaign file, campaign, the in-process row of every case: the reference)."""
    folder = tmp_path_factory.mktemp("campaign")
    for name, text in MANOEUVRES.items():
        (folder / name).write_text(textwrap.dedent(text), encoding="utf-8")
    file = folder / "tiny.yaml"
    file.write_text(textwrap.dedent(CAMPAIGN).format(line=folder / "line.yaml",
                                                     step=folder / "step.yaml"),
                    encoding="utf-8")
    campaign = load_campaign(file)
    assert campaign.case_count() == 4
    reference = {c.case_id: campaign_case.run_case(campaign, c,
                                                   reproduce_command(str(file), c.case_id))
                 for c in sampling.cases(campaign)}
    assert all(r["status"] == "ok" for r in reference.values())
    return file, campaign, reference


def assert_loopback_only(client: Client) -> None:
    """Every socket the scheduler and the workers listen on (HTTP servers too) is 127.0.0.1."""
    def listening() -> set[str]:     # nested: pickled by value to the scheduler and workers
        import psutil

        return {c.laddr.ip for c in psutil.Process().net_connections("inet")
                if c.status == psutil.CONN_LISTEN}

    addresses = set(client.run_on_scheduler(listening))
    for worker in client.run(listening).values():
        addresses |= set(worker)
    assert addresses == {"127.0.0.1"}


def stable(row: dict) -> dict:
    """The row without its volatile columns; a figure a run does not have (nan: no handwheel
    hold in a lane change) compares equal to nan, not unequal as nan == nan is."""
    return {k: "nan" if isinstance(v, float) and math.isnan(v) else v
            for k, v in row.items() if k not in VOLATILE}


def results(out: Path) -> list[dict]:
    return pq.read_table(out / "results.parquet").to_pylist()


def assert_rows_equal_reference(rows: list[dict], reference: dict[int, dict]) -> None:
    assert [r["case_id"] for r in rows] == sorted(reference)
    for row in rows:
        assert stable(row) == stable(reference[row["case_id"]])


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 over TCP (no nanny:
    nothing here restarts them, and each nanny is one more process to start)."""
    workers = 2
    folder = tmp_path_factory.mktemp("dask")
    scheduler_file = folder / "scheduler.json"
    logs = (folder / "dask.log").open("w")
    processes = [subprocess.Popen(
        ["nice", "-n", "15", str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
         "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file)],
        stdout=logs, stderr=logs)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists():
            assert processes[0].poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        processes += [subprocess.Popen(
            ["nice", "-n", "15", str(BIN / "dask"), "worker", "--scheduler-file",
             str(scheduler_file), "--host", "127.0.0.1", "--nthreads", "1",
             "--dashboard-address", "127.0.0.1:0", "--no-nanny", "--name", f"worker-{i}"],
            stdout=logs, stderr=logs)
            for i in range(workers)]
        with Client(scheduler_file=str(scheduler_file)) as client:
            client.wait_for_workers(workers, timeout=60)
            try:
                yield client
            finally:
                client.shutdown()      # scheduler and workers close (SIGTERM takes seconds)
    finally:
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        logs.close()


def campaign_command(file: Path, out: Path, client: Client) -> list[str]:
    return [str(BIN / "fwid-offline"), "campaign", str(file), "--out", str(out), "--scheduler",
            client.scheduler.address]


def test_a_killed_campaign_resumes_where_it_stopped(tiny, cluster, tmp_path, capsys):
    """The command SIGKILLed once its first case is on disk, then run again to the end."""
    file, _, reference = tiny
    out = tmp_path / "out"
    with (tmp_path / "first.log").open("w") as log:
        first = subprocess.Popen(["nice", "-n", "15", *campaign_command(file, out, cluster)],
                                 stdout=log, stderr=log, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "parts").glob("case-*.parquet")):
            assert first.poll() is None, (tmp_path / "first.log").read_text()
            assert time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
    kept = {int(p.stem.split("-")[1]) for p in (out / "parts").glob("case-*.parquet")}
    assert 1 <= len(kept) < 4
    assert not (out / "invocations.jsonl").exists()

    # the rerun: the command's own function, in this process (one Python start-up fewer)
    assert campaign_cli.run(str(file), cluster.scheduler.address, None, out, None) == 0
    assert_rows_equal_reference(results(out), reference)
    assert not list((out / "parts").glob("*"))
    (invocation,) = [json.loads(line) for line in
                     (out / "invocations.jsonl").read_text().splitlines()]
    assert invocation["cases_run"] == 4 - len(kept)
    assert "resuming" in capsys.readouterr().err
    assert (out / "report.md").read_text().startswith("# Campaign tiny")
    assert (out / "report.png").stat().st_size > 0


def test_another_campaign_is_never_mixed_into_the_results(tiny, tmp_path):
    file, _, _ = tiny
    ResultStore(tmp_path, file.read_text())
    with pytest.raises(ValueError, match="holds the results of another campaign"):
        ResultStore(tmp_path, file.read_text() + "# changed\n")


def test_a_case_that_raises_inside_the_runner_is_an_error_row(tiny):
    file, campaign, _ = tiny
    c = replace(sampling.case(campaign, 0), manoeuvre=str(file.parent / "missing.yaml"))
    row = campaign_case.run_case(campaign, c, "cmd")
    assert row["status"] == "error" and row["verdict"] == "error"
    assert row["error"].startswith("Traceback") and "missing.yaml" in row["error"]


def faulty_runner():
    """A runner (pickled by value to the workers) whose case 1 raises and case 2 hangs."""
    def runner(campaign, c, command):
        if c.case_id == 1:
            raise RuntimeError("case 1 breaks")
        if c.case_id == 2:
            time.sleep(3600)
        return {**campaign_case.input_columns(c, command), "status": "ok", "verdict": "pass",
                "error": None, "worker": str(os.getpid()), "wall_time_s": 0.0}
    return runner


def test_a_task_that_raises_or_hangs_is_recorded_and_the_campaign_goes_on(tiny, tmp_path):
    file, campaign, _ = tiny
    campaign = replace(campaign, time_limit_s=3.0)
    store = ResultStore(tmp_path, file.read_text())
    with connect(None, 1) as client:               # the default: a LocalCluster, with nannies
        assert_loopback_only(client)
        invocation = run_campaign(campaign, str(file), store, client, faulty_runner())
        assert len(client.nthreads()) == 1           # the hung worker was restarted
    rows = {r["case_id"]: r for r in store.compact().to_pylist()}
    assert sorted(rows) == list(range(4)) and invocation.cases_run == 4
    assert rows[1]["status"] == "error"
    assert "RuntimeError: case 1 breaks" in rows[1]["error"] and "Traceback" in rows[1]["error"]
    assert rows[2]["status"] == "timeout" and "time limit of 3 s" in rows[2]["error"]
    assert rows[2]["command"] == reproduce_command(str(file), 2)
    assert rows[0]["status"] == rows[3]["status"] == "ok"     # before and after the hang


def test_a_scheduler_and_two_workers_over_tcp_give_the_local_rows(tiny, cluster, tmp_path):
    file, campaign, reference = tiny
    store = ResultStore(tmp_path / "out", file.read_text())
    info = cluster.scheduler_info()
    addresses = [info["address"], *info["workers"]]
    assert len(addresses) == 3
    assert all(a.startswith("tcp://127.0.0.1:") for a in addresses), addresses
    assert_loopback_only(cluster)
    invocation = run_campaign(campaign, str(file), store, cluster)
    rows = store.compact().to_pylist()
    assert_rows_equal_reference(rows, reference)
    assert invocation.threads == 2 and invocation.cases_run == 4
    pids = {r["worker"].rsplit(":", 1)[1] for r in rows}
    assert len(pids) == 2 and str(os.getpid()) not in pids     # both workers ran cases


def test_a_killed_writers_temporary_is_removed_by_the_next_run(tiny, tmp_path):
    """SIGKILLed while writing a part, a run leaves ``.case-<id>.parquet.<pid>.tmp``: the next
    store on the folder deletes it (its writer is gone; the case has no part and runs again)
    and keeps a live writer's temporary."""
    file, _, _ = tiny
    dead = subprocess.Popen(["true"])
    dead.wait()
    parts = tmp_path / "parts"
    parts.mkdir()
    orphan = parts / f".case-1.parquet.{dead.pid}.tmp"
    live = parts / f".case-2.parquet.{os.getpid()}.tmp"
    orphan.write_bytes(b"half a parquet file")
    live.write_bytes(b"being written")
    store = ResultStore(tmp_path, file.read_text())
    assert not orphan.exists()
    assert live.exists()
    assert store.done() == set()
