"""The world's shared codes as Python enums, taken from the C++ module.

Contact kinds, strike results and event types are defined once, in the C++
world (`sonar.hpp`, `world.hpp`), and exported by the pybind11 module
`auv_world` as `ContactKind`, `StrikeResult` and `EventType`. The ROS
messages carry the same values as constants (`Contact.msg`, `Strike.srv`,
`WorldEvent.msg`; a test ties them together). This module turns the
exported enums into `IntEnum`s, whose members are plain ints to numpy, so
the batched leaves compare code arrays against them at full speed and no
Python module retypes a code.
"""

from __future__ import annotations

from enum import IntEnum

from bt_synth.scenario import world_module


def _from_world(name: str) -> type[IntEnum]:
    exported = getattr(world_module(), name)
    return IntEnum(name, {member: int(value) for member, value in exported.__members__.items()})


ContactKind = _from_world("ContactKind")
StrikeResult = _from_world("StrikeResult")
EventType = _from_world("EventType")
