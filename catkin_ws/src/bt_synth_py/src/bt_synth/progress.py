"""Progress of long work on stderr: a tqdm bar for a search and one for a campaign.

A search of a few hundred evaluations takes minutes and a campaign hours, so
both show what they have done, what they found and when they will be done.
The bars are tqdm's (rate and ETA from its smoothed timing) on stderr, so
stdout keeps only the command's result, and they are off by default when
stderr is not a terminal (a log file gets no carriage-return noise), unless
asked for. `SearchProgress` is an `on_record` hook of the evaluation
budget: evaluations done of the budget, the best normalised income so far
(or the best f when there is no income), ETA. `CampaignProgress` counts
finished runs of a campaign, those taken from earlier sessions included.
"""

from __future__ import annotations

import math
import sys
from typing import TextIO

from tqdm import tqdm

from bt_synth.search.budget import RecordPoint


def progress_wanted(requested: bool | None, stream: TextIO = sys.stderr) -> bool:
    """True when asked for, False when refused, else whether `stream` is a terminal."""
    if requested is not None:
        return requested
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


class SearchProgress:
    """A bar of charged evaluations with the best income so far; call it with each `RecordPoint`."""

    def __init__(self, budget: int, *, enabled: bool, label: str = "search", stream: TextIO = sys.stderr):
        self.label = label
        self.bar = tqdm(total=budget, desc=label, unit="eval", file=stream, disable=not enabled,
                        dynamic_ncols=True, mininterval=0.25, smoothing=0.05,
                        bar_format="{desc}: {n}/{total} evaluations |{bar}| [{elapsed}<{remaining}]")

    def __call__(self, point: RecordPoint) -> None:
        if point.best_income is not None:
            best = f"best income {_number(point.best_income)}"
        else:
            best = f"best f {_number(point.best_f)}"
        self.bar.set_description_str(f"{self.label} ({best})", refresh=False)
        self.bar.update(point.evaluations - self.bar.n)

    def close(self) -> None:
        self.bar.close()

    def __enter__(self) -> SearchProgress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class CampaignProgress:
    """A bar of finished runs (algorithm x seed) of a campaign, with the last one finished."""

    def __init__(self, total: int, *, done: int, enabled: bool, stream: TextIO = sys.stderr):
        self.bar = tqdm(total=total, initial=done, desc="campaign", unit="run", file=stream, disable=not enabled,
                        dynamic_ncols=True, mininterval=0.5, smoothing=0.0,
                        bar_format="{desc}: {n}/{total} runs |{bar}| [{elapsed}<{remaining}]")

    def finished(self, name: str) -> None:
        self.bar.set_description_str(f"campaign (last finished: {name})", refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _number(value: float) -> str:
    if math.isinf(value):
        return "-inf (unsafe)" if value < 0 else "inf"
    return f"{value:.4f}"
