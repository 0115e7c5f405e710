"""Figure set-up shared by every rsw figure: one matplotlib entry, one style, one number format.

matplotlib is imported lazily (Agg backend, PNG only) so that commands which draw nothing never pay
for it and no display is ever needed.
"""

from __future__ import annotations

from typing import Any

DPI = 150
STYLE = {
    "font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "legend.fontsize": 9.5,
    "xtick.labelsize": 10, "ytick.labelsize": 10, "axes.grid": True, "grid.alpha": 0.3,
    "lines.linewidth": 1.4, "figure.constrained_layout.use": True,
}
C_SIGMA, C_SBAR, C_DOS, C_DEC, C_PSI = "#1f4e9c", "#e07b00", "#c0392b", "#7d3c98", "#2e7d32"


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (files only, no display)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def time_label(sample_time: float) -> str:
    """The x-axis label of a time series: seconds when the scenario has a sample time, else steps."""
    return "time [s]" if sample_time != 1.0 else "step k"


def fmt_value(v: Any, digits: int = 4) -> str:
    """A table cell: '-' for None, floats to `digits` significant digits, anything else as is."""
    return "-" if v is None else (f"{v:.{digits}g}" if isinstance(v, float) else str(v))
