"""scripts/reality_gap.py: its rank correlation and its reading of a closed-loop bag at the horizon."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from test_exec_bag_analysis import (
    store,  # noqa: F401  (a fixture the tests below take by name)
    write_map_bag,
)

TOP = Path(__file__).resolve().parents[2]


def load_script():
    spec = importlib.util.spec_from_file_location("reality_gap", TOP / "scripts" / "reality_gap.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_spearman_is_one_for_the_same_order_minus_one_reversed_and_averages_ties():
    gap = load_script()
    assert gap.spearman([0.8, 0.6, 0.7], [0.81, 0.55, 0.72]) == pytest.approx(1.0)
    assert gap.spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    # Ties: ranks [1.5, 1.5, 3] against [1, 2, 3].
    expected = np.corrcoef([1.5, 1.5, 3], [1, 2, 3])[0, 1]
    assert gap.spearman([5, 5, 9], [1, 2, 3]) == pytest.approx(expected)
    with pytest.raises(ValueError):
        gap.spearman([1], [1])


def test_closed_loop_figures_are_the_last_ones_at_or_before_the_horizon(store, tmp_path):  # noqa: F811
    gap = load_script()
    counts = np.zeros((5, 10), dtype=np.int64)
    counts[0, :] = 1
    counts[1, :5] = 2
    bag = tmp_path / "run.bag"
    # /fleet/state at T0 .. T0 + 2 (coverage 0 in every message), grids at T0 (empty) and T0 + 1.
    write_map_bag(store, bag, counts=counts, red_tracks={"red_0": [(5, 5), (50, 5), (95, 5)]})
    t0 = 100.0
    late = gap.closed_loop_figures(bag, "red", t0 + 5)
    assert late["overlap"] == pytest.approx(5 / 15)
    assert late["sim_time"] == pytest.approx(t0 + 2)
    early = gap.closed_loop_figures(bag, "red", t0 + 0.5)       # only the empty grid so far
    assert early["overlap"] == 0.0 and early["sim_time"] == pytest.approx(t0)
    with pytest.raises(RuntimeError, match="no /fleet/state"):
        gap.closed_loop_figures(bag, "red", t0 - 1)
