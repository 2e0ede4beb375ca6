"""The topics a mission bag records, named from the scenario before the run starts.

`rosbag record -e REGEX` finds the topics that match by asking the master
now and then, so a topic advertised after the recorder started is
recorded only from its next look on: at ten times real time `make demo`'s
bag held five of the six red vehicles' BT statuses and commands only from
10-12 s of sim time on, although their executive published from 4.5 s
(its topics are advertised a moment after the recorder starts). A topic named on the command line is
subscribed at once, and each publisher connects as soon as it advertises,
so nothing is lost. `scripts/run_mission.sh` therefore names them
(`mission_topics`) and hands the list to `launch/mission.launch`
(`record_topics`); the launch's regex, which `MISSION_TOPIC` mirrors, stays
for a run launched without the list.

    python -m auv_bt_exec.mission_topics SCENARIO      # a shipped name or a file; the list on one line
"""

from __future__ import annotations

import re
import sys

from bt_synth.errors import InputError
from bt_synth.scenario import Scenario, load_scenario, resolve_scenario

FLEET_TOPICS = ("/clock", "/fleet/state", "/fleet/events", "/fleet/markers", "/fleet/coverage")
VEHICLE_TOPICS = ("odom", "cmd", "status", "contacts", "bt/status", "bt/running_xml")
# the regex of launch/mission.launch's recorder when no list is given
MISSION_TOPIC = re.compile(r"/clock|/fleet/(state|events|markers|coverage(/.*)?)|"
                           r"/[a-z]+_[0-9]+/(odom|cmd|status|contacts|bt/status|bt/running_xml)")


def mission_topics(scenario: Scenario) -> list[str]:
    """Every topic of a mission of `scenario` its bag keeps: the fleet's, each team's coverage, each vehicle's."""
    vehicles = scenario.world.vehicles
    teams = list(dict.fromkeys(v.team for v in vehicles))
    return (list(FLEET_TOPICS) + [f"/fleet/coverage/{team}" for team in teams]
            + [f"/{v.name}/{kind}" for v in vehicles for kind in VEHICLE_TOPICS])


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m auv_bt_exec.mission_topics SCENARIO (a shipped name or a YAML file)", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(resolve_scenario(args[0]))
    except InputError as err:
        print(f"mission_topics: {err}", file=sys.stderr)
        return 2
    print(" ".join(mission_topics(scenario)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
