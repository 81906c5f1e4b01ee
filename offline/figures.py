"""Writing a figure, the one way every report and benchmark does it: matplotlib's
non-interactive backend (no screen on a HIL host or in CI), a tight layout, one PNG at
``DPI``, the figure closed so a long campaign does not keep them all in memory.

Import it where a plot is drawn (``from fwid.offline.figures import plt, save_figure``):
matplotlib is the optional ``plot`` extra."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

__all__ = ["DPI", "plt", "save_figure"]

DPI = 110


def save_figure(figure: Figure, path: Path) -> Path:
    """Lay ``figure`` out, write it to ``path`` (its folder made if missing), close it."""
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)
    plt.close(figure)
    return path
