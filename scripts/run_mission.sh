#!/usr/bin/env bash
# Runs a closed-loop mission headless (fleet_sim + one bt_executive per team), records a bag and
# one .btlog per vehicle, then analyses the bag without ROS (rosbags): prints a summary and writes
# mission.png (coverage over time, root status per tick per vehicle) and mission_map.png (the
# paper's Fig. 7 style: area, obstacles, threats, tracks, cells searched once and again).
#
#   scripts/run_mission.sh [-s scenario] [-t sim_seconds] [-r real_time_factor] [-o out_dir]
#                          [--red-tree file.xml] [--blue-tree file.xml] [--seed K]
# Defaults: coop_search, 120 s, 5x, out/mission, the scenario's own seed. --seed K runs the world
# of run 0 of `bt-synth evaluate --seed K` (the same obstacles, starts and noise), and fleet_sim
# steps at the mission's physics_dt, as the rollouts do. Uses its own ROS
# master port (11411 unless ROS_MISSION_PORT is set), so it does not disturb another ROS graph.
set -eo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
scenario=coop_search; duration=120; rtf=5; out="$top/out/mission"; red_tree=""; blue_tree=""; seed=""
while [ $# -gt 0 ]; do
  case "$1" in
    -s) scenario=$2; shift 2;;
    -t) duration=$2; shift 2;;
    -r) rtf=$2; shift 2;;
    -o) out=$2; shift 2;;
    --red-tree) red_tree=$2; shift 2;;
    --blue-tree) blue_tree=$2; shift 2;;
    --seed) seed=$2; shift 2;;
    -h|--help) sed -n 2,12p "$0"; exit 0;;
    *) echo "run_mission.sh: unknown argument '$1' (see --help)" >&2; exit 2;;
  esac
done
source "$top/env.sh"
# roslaunch runs nodes in ~/.ros: tree paths must be absolute.
absolute() { [ -f "$1" ] || { echo "run_mission.sh: $1: no such tree file" >&2; exit 2; }
             echo "$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"; }
[ -n "$red_tree" ] && [ "$red_tree" != none ] && red_tree=$(absolute "$red_tree")
[ -n "$blue_tree" ] && [ "$blue_tree" != none ] && blue_tree=$(absolute "$blue_tree")
mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -rf "$out/btlogs" "$out/mission.bag"
port=${ROS_MISSION_PORT:-11411}
export ROS_MASTER_URI=http://localhost:$port
args=(scenario:="$scenario" real_time_factor:="$rtf" record:=true bag:="$out/mission.bag"
      btlog_dir:="$out/btlogs" output:=log)
[ -n "$red_tree" ] && args+=(red_tree:="$red_tree")
[ -n "$blue_tree" ] && args+=(blue_tree:="$blue_tree")
# The world of the rollouts: their physics step and, with --seed K, run 0's world seed of K.
world=$(python - "$scenario" "$seed" <<'PY'
import sys
from bt_synth.errors import InputError
from bt_synth.rollout import world_seeds
from bt_synth.scenario import load_scenario, resolve_scenario
try:
    seed = int(sys.argv[2]) if sys.argv[2] else None
    scenario = load_scenario(resolve_scenario(sys.argv[1]))
except ValueError:
    sys.exit(f"run_mission.sh: --seed must be an integer, not '{sys.argv[2]}'")
except InputError as err:
    sys.exit(f"run_mission.sh: {err}")
dt = scenario.mission.physics_dt if scenario.mission else 0
print(dt, -1 if seed is None else world_seeds(seed, scenario.seed, 1)[0])
PY
)
read -r physics_dt world_seed <<<"$world"
args+=(physics_dt:="$physics_dt" seed:="$world_seed")
# The bag's topics named from the scenario: subscribed at once, none lost at the start (auv_bt_exec.mission_topics).
topics=$(python -m auv_bt_exec.mission_topics "$scenario") || exit 2
args+=(record_topics:="$topics")
roslaunch -p "$port" "$top/launch/mission.launch" "${args[@]}" >"$out/roslaunch.log" 2>&1 &
launch_pid=$!
trap 'kill -INT $launch_pid 2>/dev/null || true' EXIT
wall_limit=$(python - "$duration" "$rtf" <<'PY'
import sys; print(int(float(sys.argv[1]) / max(float(sys.argv[2]), 0.1) * 2 + 60))
PY
)
echo "mission: $scenario for $duration s of sim time at ${rtf}x (wall limit ${wall_limit} s), output in $out"
python - "$duration" "$wall_limit" <<'PY'
import sys, time
import rospy
from rosgraph_msgs.msg import Clock
duration, limit = float(sys.argv[1]), float(sys.argv[2])
start = time.time()
while True:
    try:
        rospy.init_node("run_mission_clock", anonymous=True, disable_signals=True)
        break
    except Exception:
        if time.time() - start > 30: sys.exit("run_mission.sh: no ROS master came up (see roslaunch.log)")
        time.sleep(0.5)
while True:
    try:
        msg = rospy.wait_for_message("/clock", Clock, timeout=5.0)
    except rospy.ROSException:
        sys.exit("run_mission.sh: /clock is not running (see roslaunch.log)")
    if msg.clock.to_sec() >= duration:
        break
    if time.time() - start > limit:
        sys.exit(f"run_mission.sh: sim time reached only {msg.clock.to_sec():.1f} s in {limit:.0f} s wall")
    time.sleep(0.2)
PY
kill -INT $launch_pid
wait $launch_pid || true
trap - EXIT
bag="$out/mission.bag"
[ -f "$bag" ] || { [ -f "$bag.active" ] && mv "$bag.active" "$bag"; }
[ -f "$bag" ] || { echo "run_mission.sh: no bag was recorded (see $out/roslaunch.log)" >&2; exit 1; }
python - "$bag" "$out/mission.png" "$scenario" <<'PY'
import sys
from auv_bt_exec.bag_analysis import analyse_bag, plot_summary
summary = analyse_bag(sys.argv[1])
print(summary.text())
plot_summary(summary, sys.argv[2], title=f"{sys.argv[3]}: closed loop through ROS")
print(f"plot: {sys.argv[2]}")
PY
python -m auv_bt_exec.mission_map "$bag" -o "$out/mission_map.png" --title "$scenario${seed:+, seed $seed}"
echo "bag: $bag; Groot2 replay files: $out/btlogs/*.btlog"
