"""Whether this process may take real-time scheduling (root, as in CI, or LimitRTPRIO)."""

from __future__ import annotations

import subprocess


def may_use_sched_fifo() -> bool:
    """True where a child may run at SCHED_FIFO 1 (chrt, util-linux): the test process itself
    is left as it is."""
    return subprocess.run(["chrt", "-f", "1", "true"], capture_output=True).returncode == 0
