"""systemd's notify protocol: one datagram to $NOTIFY_SOCKET per message.

Written directly (the ``sdnotify`` package swallows every error). A leading ``@`` names a
socket in the abstract namespace.
"""

from __future__ import annotations

import os
import socket


class Notifier:
    def __init__(self, environ: dict[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        address = env.get("NOTIFY_SOCKET", "")
        self.address = "\0" + address[1:] if address.startswith("@") else address
        usec = env.get("WATCHDOG_USEC", "")
        self.watchdog_interval = int(usec) / 2e6 if usec.isdigit() and int(usec) > 0 else None
        # As sd_watchdog_enabled(3): WATCHDOG_PID, when set, names the process the watchdog is
        # meant for; a process that merely inherited the environment must not ping.
        pid = env.get("WATCHDOG_PID", "")
        if pid and pid != str(os.getpid()):
            self.watchdog_interval = None
        self._socket: socket.socket | None = None
        if self.address:
            self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            self._socket.setblocking(False)
        self._last_watchdog = float("-inf")

    @property
    def enabled(self) -> bool:
        return self._socket is not None

    def send(self, *fields: str) -> bool:
        if self._socket is None:
            return False
        try:
            self._socket.sendto("\n".join(fields).encode(), self.address)
            return True
        except OSError:
            return False

    def ready(self, now: float, status: str) -> None:
        """READY=1 with the status and, when the watchdog is on, the first ping: one datagram,
        so the watchdog systemd arms at READY=1 starts from a ping."""
        fields = ["READY=1", f"STATUS={status}"]
        ping = self.watchdog_interval is not None
        if ping:
            fields.append("WATCHDOG=1")
        if self.send(*fields) and ping:
            self._last_watchdog = now

    def watchdog(self, now: float) -> None:
        """Ping at half of WATCHDOG_USEC; call from the loop only while it is healthy."""
        if self.watchdog_interval is not None and now - self._last_watchdog >= \
                self.watchdog_interval and self.send("WATCHDOG=1"):
            # Only a ping that left counts: one refused (EAGAIN on a full queue) is retried on
            # the next tick instead of half a watchdog period later.
            self._last_watchdog = now

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None
