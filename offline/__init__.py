"""``fwid-offline``: the plant and the control core in lockstep on a simulated clock."""
