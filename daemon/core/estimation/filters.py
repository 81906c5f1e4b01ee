"""Small discrete filters shared by the estimators (plain floats)."""

from __future__ import annotations

MAX_SAMPLE_GAP = 0.1   # s: samples further apart give no difference (the signal was gone)


class LowPass:
    """First-order low pass with time constant ``tau``, starting at its first input."""

    def __init__(self, tau: float) -> None:
        self.tau = tau
        self.value: float | None = None

    def update(self, x: float, dt: float) -> float:
        if self.value is None:
            self.value = x
        else:
            self.value += dt / (self.tau + dt) * (x - self.value)
        return self.value

    def reset(self) -> None:
        self.value = None


class FilteredDerivative:
    """Backward difference of a sampled signal, smoothed by a first-order low pass with time
    constant ``tau``; timed by the samples, not by the caller's ticks.

    A tick that sees the previous sample again (its frame came late) adds nothing, and the
    next difference is taken over the samples' own interval: timed by the ticks, the repeat
    reads as a zero rate and the sample after it as a double one. Samples more than
    ``MAX_SAMPLE_GAP`` apart (the signal was gone) start the difference afresh.
    """

    def __init__(self, tau: float) -> None:
        self.tau = tau
        self.previous: float | None = None
        self.previous_time = 0.0
        self.value = 0.0

    def update(self, x: float, time: float) -> float:
        """The filtered rate after the sample ``x`` taken at ``time`` (s)."""
        interval = time - self.previous_time
        if self.previous is None or interval > MAX_SAMPLE_GAP:
            self.value = 0.0
        elif interval <= 0.0:
            return self.value        # the same sample again (or one older): nothing new
        else:
            raw = (x - self.previous) / interval
            self.value += interval / (self.tau + interval) * (raw - self.value)
        self.previous = x
        self.previous_time = time
        return self.value

    def reset(self) -> None:
        self.previous = None
        self.value = 0.0


class ComplementaryFilter:
    """A value integrated from its rate of change and pulled toward a measurement of it with
    ``time_constant`` (first-order crossover): the measurement's low frequencies, the rate's
    high ones. Starts at its first measurement."""

    def __init__(self) -> None:
        self.value: float | None = None

    def update(self, measured: float, rate: float, dt: float, time_constant: float) -> float:
        if self.value is None:
            self.value = measured
            return measured
        self.value += dt * rate
        self.value += min(1.0, dt / time_constant) * (measured - self.value)
        return self.value

    def reset(self) -> None:
        self.value = None
