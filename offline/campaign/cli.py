"""``fwid-offline campaign``: load and validate the file (exit 78 on a configuration error), then
run one case here (``--case``) or every unfinished case on Dask, compact, and write the report.
Ctrl-C keeps every finished case: the same command resumes."""

from __future__ import annotations

import sys
from pathlib import Path

from fwid.config.loader import ConfigError, exit_on_config_error, read_text
from fwid.offline.campaign.spec import Campaign, campaign_path, load_campaign


def _print_case(campaign: Campaign, file: str, case_id: int) -> int:
    from fwid.offline.campaign.case import run_case
    from fwid.offline.campaign.execute import reproduce_command
    from fwid.offline.campaign.sampling import case

    row = run_case(campaign, case(campaign, case_id), reproduce_command(file, case_id))
    for key, value in row.items():
        if key != "error":
            print(f"{key}: {value}")
    if row["error"]:
        print(row["error"], file=sys.stderr)
    return 0 if row["status"] == "ok" else 1


def run(file: str, scheduler: str | None, workers: int | None, out: Path | None,
        case_id: int | None) -> int:
    try:
        path = campaign_path(file)
        campaign = load_campaign(path)
        text = read_text(path)
    except ConfigError as error:
        exit_on_config_error(error)
    if case_id is not None:
        return _print_case(campaign, file, case_id)

    from fwid.offline.campaign.execute import connect, log_invocation, run_campaign
    from fwid.offline.campaign.report import write_report
    from fwid.offline.campaign.store import ResultStore

    out = out or Path("reports/campaigns") / campaign.name
    store = ResultStore(out, text)
    store.compact()
    try:
        with connect(scheduler, workers) as client:
            invocation = run_campaign(campaign, file, store, client)
    except KeyboardInterrupt:
        kept = len(store.compact())
        print(f"\ninterrupted: {kept} of {campaign.case_count()} cases kept in {store.results}; "
              "the same command resumes", file=sys.stderr)
        return 130
    rows = store.compact().to_pylist()
    log_invocation(out, invocation)
    report = write_report(campaign, rows, out)
    print(f"{invocation.cases_run} cases run now in {invocation.wall_time_s:.1f} s on "
          f"{invocation.threads} worker threads; {len(rows)} of {invocation.cases_total} in "
          f"{store.results}\nreport: {report}")
    return 0
