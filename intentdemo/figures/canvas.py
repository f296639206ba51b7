"""Where the figures meet matplotlib. pyplot is loaded by the first figure drawn, never on import:
``import intentdemo`` and a sweep's main process do not load matplotlib (the library selects no
backend; the command line selects Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def pyplot():
    """matplotlib.pyplot (imported on first use: the documented lazy load of this package)."""
    import matplotlib.pyplot as plt
    return plt


def legend_line(**kw):
    """An artist for a legend entry only (a Line2D with no data)."""
    from matplotlib.lines import Line2D
    return Line2D([], [], **kw)


def ellipse(centre, cov, **kw):
    """The 1σ ellipse {c + v : vᵀ Σ⁻¹ v = 1} of a 2 × 2 covariance Σ, a matplotlib patch."""
    from matplotlib.patches import Ellipse
    lam, V = np.linalg.eigh(0.5 * (np.asarray(cov) + np.asarray(cov).T))   # ascending
    minor, major = 2 * np.sqrt(np.maximum(lam, 0.0))
    angle = float(np.degrees(np.arctan2(V[1, 1], V[0, 1])))                # of the major axis
    return Ellipse(centre, width=major, height=minor, angle=angle, **kw)


def null_formatter():
    """A tick formatter that prints nothing (matplotlib's NullFormatter)."""
    from matplotlib.ticker import NullFormatter
    return NullFormatter()


def unique_legend(ax, **kw):
    """A legend of the labelled artists, each label once."""
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    if unique:
        ax.legend(unique.values(), unique.keys(), fontsize=8, **kw)


#: where a legend goes that must cover nothing of its panel: right of the axes, top-aligned
OUTSIDE = dict(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)


def plain_log_ticks(axis) -> None:
    """Tick labels of a log ``axis`` (``ax.xaxis``/``ax.yaxis``) as plain numbers (0.5, 2, 8 instead of
    5×10⁻¹, 2×10⁰), minor ticks labelled too where the axis spans less than a decade."""
    from matplotlib.ticker import FuncFormatter, LogLocator
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    lo, hi = sorted(axis.get_view_interval())
    axis.set_major_formatter(plain)
    if hi < 10 * lo:
        axis.set_minor_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_minor_formatter(plain)
    else:
        axis.set_minor_formatter(null_formatter())


def save(fig, path: Path) -> Path:
    """Write ``fig`` (format from the suffix) and close it."""
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    pyplot().close(fig)
    return path
