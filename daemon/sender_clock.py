"""When a periodic frame was sent, read from when it arrived: the sender's cycle grid.

A frame's receive time is its send time plus a latency that varies from frame to frame (the
sender's and the receiver's scheduling, the bus): up to several milliseconds on a 10 ms cycle
in a real-time run. A difference or a fit over receive times reads that jitter as motion. The
sender, though, sends on its own grid of whole cycles: each frame is taken to be sent one or
more whole cycles after the previous one, no later than it arrived. The grid follows the
earliest arrivals at once (the lower envelope of the latency) and later ones by a small share,
so it follows the sender's clock drift but not the jitter.
"""

from __future__ import annotations

DRIFT_SHARE = 0.01   # of a frame's lateness over the grid the grid moves by (chosen)


class SenderClock:
    def __init__(self, cycle: float, restart_after: float) -> None:
        self.cycle = cycle                   # s, the message's DBC cycle time
        self.restart_after = restart_after   # s without a frame after which the grid restarts
        self.sent: float | None = None       # s, the newest frame's send time on the grid

    def update(self, received: float) -> float:
        """The send time of the frame received at ``received`` (s)."""
        if self.sent is None or not 0.0 < received - self.sent <= self.restart_after:
            self.sent = received
            return received
        cycles = max(1, round((received - self.sent) / self.cycle))
        on_grid = self.sent + cycles * self.cycle
        late = received - on_grid
        self.sent = received if late < 0.0 else on_grid + DRIFT_SHARE * late
        return self.sent

    def reset(self) -> None:
        self.sent = None
