"""The world's shared codes as Python enums, their values taken from the C++ module.

Contact kinds, strike results and event types are defined once, in the C++
world (`sonar.hpp`, `world.hpp`), and exported by the pybind11 module
`auv_world` as the enums `ContactKind`, `StrikeResult` and `EventType`. The
ROS messages carry the same values as constants (`Contact.msg`,
`Strike.srv`, `WorldEvent.msg`). Here they become `IntEnum`s, whose members
are plain ints to numpy, so the batched leaves compare code arrays against
them at full speed and no Python module retypes a value.

The member names are written out (so that a type checker and a reader see
them); every value is read from `auv_world`, and a test checks that the
names are exactly those the C++ module and the messages define.
"""

from __future__ import annotations

from enum import IntEnum

from bt_synth.scenario import world_module

_world = world_module()


class ContactKind(IntEnum):
    """What a sonar contact has been classified as (`Contact.kind`)."""

    UNKNOWN = int(_world.ContactKind.UNKNOWN)
    OBSTACLE = int(_world.ContactKind.OBSTACLE)
    FRIEND = int(_world.ContactKind.FRIEND)
    ENEMY = int(_world.ContactKind.ENEMY)


class StrikeResult(IntEnum):
    """The world's answer to a strike request (`Strike.srv` result); negative: not fired."""

    MISS = int(_world.StrikeResult.MISS)
    HIT = int(_world.StrikeResult.HIT)
    DESTROYED = int(_world.StrikeResult.DESTROYED)
    SHOOTER_DISABLED = int(_world.StrikeResult.SHOOTER_DISABLED)
    NO_CAPACITY = int(_world.StrikeResult.NO_CAPACITY)
    RELOADING = int(_world.StrikeResult.RELOADING)
    OUT_OF_RANGE = int(_world.StrikeResult.OUT_OF_RANGE)
    INVALID_TARGET = int(_world.StrikeResult.INVALID_TARGET)


class EventType(IntEnum):
    """The kind of a world event (`WorldEvent.type`, `events()['type']`)."""

    COLLISION = int(_world.EventType.COLLISION)
    OUT_OF_BOUNDS = int(_world.EventType.OUT_OF_BOUNDS)
    DETECTION = int(_world.EventType.DETECTION)
    CLASSIFICATION = int(_world.EventType.CLASSIFICATION)
    STRIKE = int(_world.EventType.STRIKE)
    HIT = int(_world.EventType.HIT)
    DESTROYED = int(_world.EventType.DESTROYED)
