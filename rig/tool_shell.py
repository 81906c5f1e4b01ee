"""Run outside tools (can-utils, ip) during a measurement without forking the caller."""

from __future__ import annotations

import subprocess


class ToolShell:
    """A shell started before the measurement that runs can-utils on request: forking the
    large test process during a measurement stalls user-mode Linux's single CPU for longer
    than an input timeout, which would be the test disturbing what it measures."""

    def __init__(self) -> None:
        self.shell = subprocess.Popen(["sh"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True)

    def run(self, command: str) -> None:
        """Run ``command`` in the shell and wait until it has finished."""
        stdin, stdout = self.shell.stdin, self.shell.stdout
        if stdin is None or stdout is None or self.shell.poll() is not None:
            raise RuntimeError("tool shell is not running")
        stdin.write(f"{command}; echo done\n")
        stdin.flush()
        if stdout.readline().strip() != "done":
            raise RuntimeError(f"tool shell ended while running: {command}")

    def close(self) -> None:
        if self.shell.stdin is not None:
            self.shell.stdin.close()
        self.shell.wait(5)
