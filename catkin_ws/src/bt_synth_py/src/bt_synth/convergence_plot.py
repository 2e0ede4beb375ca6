"""Convergence curves: best normalised income against fitness evaluations (paper Fig. 9-11).

A run's curve is its convergence record read as a step function over the
evaluation count: the value at n is the best income after n charged
evaluations. Two rules make runs comparable point by point:

- a run that stopped before the budget (converged, or reached a target)
  keeps its last best up to the budget: it would not have lost it;
- before a run's first safe tree its best income is -inf; it is drawn as 0,
  the income of "nothing useful yet", so medians stay defined.

`plot_convergence` draws, per algorithm, the median over its runs and the
band between the 25th and 75th percentiles, one colour each, with the
yardstick (1.0: the manual tree, or the optimum of a decision problem)
and 0.95 of it as horizontal lines. A single run (`bt-synth synth --out`)
is the same picture with a band of zero width. A long title is wrapped
onto as many lines as it needs (never cut at the figure's edge); counts in
labels agree with their number (`counted`: "1 run", "10 runs"). PNG through
matplotlib's Agg backend, written atomically.
"""

from __future__ import annotations

import io
import math
import textwrap
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from bt_synth.atomic import write_bytes_atomic


def income_curve(record: Iterable[Mapping], budget: int) -> np.ndarray:
    """Best income after 1..budget evaluations from a record of {"evaluations", "best_income"} points."""
    curve = np.full(budget, np.nan)
    for point in record:
        n = int(point["evaluations"])
        if 1 <= n <= budget:
            curve[n - 1] = _income(point.get("best_income"))
    last = 0.0
    for k in range(budget):                     # forward fill: gaps and the tail after an early stop
        if np.isnan(curve[k]):
            curve[k] = last
        last = curve[k]
    return curve


def quartiles(curves: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per evaluation: 25th percentile, median and 75th percentile over the runs."""
    stack = np.vstack(curves)
    q25, median, q75 = np.percentile(stack, [25.0, 50.0, 75.0], axis=0)
    return q25, median, q75


TITLE_WIDTH = 90                                # characters per title line at the title's font size


def counted(count: int, noun: str, plural: str | None = None) -> str:
    """`count` with its noun in the right number: "1 seed", "10 seeds"."""
    return f"{count} {noun if count == 1 else (plural or noun + 's')}"


def plot_convergence(path, curves: Mapping[str, Sequence[np.ndarray]], *, title: str,
                     yardstick: str = "manual tree") -> None:
    """Median and IQR band of best income per algorithm; writes a PNG to `path` atomically."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8.0, 5.0), dpi=110)
    axes = figure.add_subplot(1, 1, 1)
    colours = matplotlib.colormaps["tab10"]
    top = 1.0
    for k, (name, runs) in enumerate(curves.items()):
        if not runs:
            continue
        q25, median, q75 = quartiles(runs)
        x = np.arange(1, len(median) + 1)
        colour = colours(k % 10)
        label = f"{name} (median of {counted(len(runs), 'run')})" if len(runs) > 1 else name
        axes.plot(x, median, color=colour, linewidth=1.8, label=label, drawstyle="steps-post")
        if len(runs) > 1:
            axes.fill_between(x, q25, q75, color=colour, alpha=0.18, linewidth=0, step="post")
        top = max(top, float(np.max(q75)))
    axes.axhline(1.0, color="black", linewidth=1.0, linestyle="-", label=f"{yardstick} (1.0)")
    axes.axhline(0.95, color="black", linewidth=0.8, linestyle="--", label="0.95")
    axes.set_xlabel("fitness evaluations")
    axes.set_ylabel(f"best normalised income (f / f of the {yardstick})")
    axes.set_title(textwrap.fill(title, TITLE_WIDTH), fontsize=10)
    axes.set_ylim(bottom=max(0.0, axes.get_ylim()[0]), top=top * 1.05)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="lower right", fontsize=8)
    figure.text(0.01, 0.01, "band: 25th-75th percentile; no safe tree yet counts 0; a run that stopped early "
                "keeps its last best", fontsize=7, color="dimgray")
    figure.tight_layout(rect=(0, 0.03, 1, 1))
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    write_bytes_atomic(path, buffer.getvalue())


def _income(value) -> float:
    if value is None or isinstance(value, str):
        return 0.0                               # "-inf" in JSON records, None: no safe tree yet
    value = float(value)
    return 0.0 if not math.isfinite(value) else value
