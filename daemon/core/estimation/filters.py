"""Small discrete filters shared by the estimators (plain floats)."""

from __future__ import annotations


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
    """Backward difference smoothed by a first-order low pass with time constant ``tau``."""

    def __init__(self, tau: float) -> None:
        self.tau = tau
        self.previous: float | None = None
        self.value = 0.0

    def update(self, x: float, dt: float) -> float:
        if self.previous is not None and dt > 0.0:
            raw = (x - self.previous) / dt
            self.value += dt / (self.tau + dt) * (raw - self.value)
        self.previous = x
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
