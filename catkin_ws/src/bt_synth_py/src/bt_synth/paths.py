"""Where the shipped data lives: the bt_synth_py catkin package's folders.

The Python package is installed editable from catkin_ws/src/bt_synth_py, so
the library, trees and scenarios are found next to it, the same files that
roslaunch finds with $(find bt_synth_py) / $(find auv_dynamics_cpp).
"""

from __future__ import annotations

from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[2]          # catkin_ws/src/bt_synth_py
WORKSPACE_SRC = PACKAGE_ROOT.parent                          # catkin_ws/src
LIBRARY_DIR = PACKAGE_ROOT / "library"
TREES_DIR = PACKAGE_ROOT / "trees"
SCENARIOS_DIR = WORKSPACE_SRC / "auv_dynamics_cpp" / "scenarios"
DEFAULT_LIBRARY = LIBRARY_DIR / "auv_default.yaml"
REFERENCE_TREE = TREES_DIR / "reference_fig8.xml"
