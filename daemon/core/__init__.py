"""The pure control core: measurements in, torque commands and status out. No I/O, no clock."""
