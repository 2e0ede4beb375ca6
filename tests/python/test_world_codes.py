"""The world's codes exist once: the C++ enums exported by auv_world, which the ROS message and
service constants, the observation's array codes and the executive all agree with."""

from __future__ import annotations

import re

import pytest

import auv_world
from bt_synth import observation, paths
from bt_synth.world_codes import ContactKind, EventType, StrikeResult

MSG_DIR = paths.WORKSPACE_SRC / "auv_dynamics_cpp"


def constants(relative: str) -> dict[str, int]:
    """NAME=value constants of a .msg or .srv file (both halves of a .srv)."""
    found = {}
    for line in (MSG_DIR / relative).read_text().splitlines():
        m = re.match(r"^\s*u?int\d+\s+([A-Z_][A-Z0-9_]*)\s*=\s*(-?\d+)", line)
        if m:
            found[m.group(1)] = int(m.group(2))
    return found


@pytest.mark.parametrize("enum, relative", [
    (ContactKind, "msg/Contact.msg"),
    (StrikeResult, "srv/Strike.srv"),
    (EventType, "msg/WorldEvent.msg"),
], ids=["contact kinds", "strike results", "event types"])
def test_message_constants_are_the_world_enums(enum, relative):
    assert constants(relative) == {member.name: int(member) for member in enum}


def test_the_python_enums_are_the_ones_the_cpp_module_exports():
    for enum in (ContactKind, StrikeResult, EventType):
        exported = getattr(auv_world, enum.__name__)
        assert {name: int(value) for name, value in exported.__members__.items()} == \
            {member.name: int(member) for member in enum}


def test_observation_and_executive_codes_are_taken_from_the_enums():
    assert (observation.UNKNOWN, observation.OBSTACLE, observation.FRIEND, observation.ENEMY) == \
        (ContactKind.UNKNOWN, ContactKind.OBSTACLE, ContactKind.FRIEND, ContactKind.ENEMY)
    assert observation.KIND_NAMES == {"unknown": 0, "obstacle": 1, "friend": 2, "enemy": 3}
    assert (observation.STRIKE_MISS, observation.STRIKE_HIT, observation.STRIKE_DESTROYED) == \
        (StrikeResult.MISS, StrikeResult.HIT, StrikeResult.DESTROYED)
    from auv_bt_exec.bag_analysis import EVENT_NAMES
    from auv_bt_exec.executive import STRIKE_UNAVAILABLE
    assert STRIKE_UNAVAILABLE == StrikeResult.INVALID_TARGET
    assert EVENT_NAMES[int(EventType.CLASSIFICATION)] == "classification"
