"""``fwid-diag``: candump-style, DBC-aware bus diagnostics."""
