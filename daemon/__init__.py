"""The stability controller daemon: a pure control core (:mod:`daemon.core`) in a thin
real-time CAN I/O shell."""
