#!/usr/bin/env python3
"""Benchmarks and numerical checks of the fleet simulator (auv_dynamics_cpp).

Sections (all by default; pick with --only):
  batch       vehicle-steps per second of the pybind11 batch module, one core,
              64 worlds x 12 vehicles, with sonar and coverage on and physics
              only; per second of wall time and per second of this thread's
              CPU time (the figure to compare on a machine shared with other
              jobs), with the load average around it. Then the world of the
              fitness rollouts (bench_fitness.py's population of 16 trees x
              16 runs): coop_search.yaml, 256 worlds x 8 vehicles, physics
              step 0.05 s, 20 steps per 1 s control tick, the red vehicles
              sweeping north-south lanes at 2 m/s (coverage and sonar at work
              as in a search), step only and with the rollout's per-tick
              read-out (states, trimmed contacts, coverage fractions, the
              coverage map every 5 ticks) and commands. With --baseline DIR
              (a directory holding another build's auv_world module, e.g. a
              copy of catkin_ws/devel/lib/python3/dist-packages/auv_world*.so
              taken before a change) every trial of this build is paired
              with one of that build, run alternately, and the ratio of the
              two is printed: the figure to trust on a loaded machine. (Two
              builds of one pybind11 module cannot share a process: both
              register the same C++ types; the baseline's trials run in a
              child process of this script);
  node        fleet_sim, 12 vehicles at 50 Hz: highest real-time factor and
              CPU use (starts its own roscore on a free port);
  rk4         largest physics step whose closed-loop trajectory stays within
              1 % of the 50 Hz one over 600 s;
  controller  speed and heading step responses for several controller
              periods (why the defaults are what they are).

Run after `source env.sh` (needs the built catkin workspace):
  python scripts/bench_sim.py            # everything, about 2 minutes
  python scripts/bench_sim.py --only batch,rk4
  python scripts/bench_sim.py --only batch --baseline /tmp/auv_world_before
"""
import argparse
import math
import os
import pathlib
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEVEL = ROOT / "catkin_ws" / "devel" / "lib" / "python3" / "dist-packages"
if str(DEVEL) not in sys.path:
    sys.path.append(str(DEVEL))
import auv_world  # noqa: E402  (a baseline trial's PYTHONPATH puts its build first)

SCENARIOS = ROOT / "catkin_ws" / "src" / "auv_dynamics_cpp" / "scenarios"
DEFAULT = str(SCENARIOS / "default.yaml")
COOP = str(SCENARIOS / "coop_search.yaml")
ROLLOUT_WORLDS, ROLLOUT_DT, ROLLOUT_STEPS = 256, 0.05, 20   # bench_fitness.py's part 2, coop_search's mission


# ----------------------------------------------------------------------------- batch
def measure_batch(worlds=64, seconds=4.0, sensors=True, mode="step only"):
    """(vehicle-steps per wall second, per CPU second of this thread) of one timed stretch."""
    headings = np.linspace(-math.pi, math.pi, 12, endpoint=False)
    b = auv_world.Batch(DEFAULT, seeds=list(range(worlds)), sensors=sensors, coverage=sensors)
    b.set_commands(1.5, headings)
    b.step(50)
    steps = 0
    t0, c0 = time.perf_counter(), time.thread_time()
    while time.perf_counter() - t0 < seconds:
        if mode == "rollout loop":
            # What a rollout does every 0.5 s of sim time: read the
            # world, decide, command.
            b.states()
            if sensors:
                b.contacts()
            b.events()
            b.set_commands(1.5, headings + 0.01 * steps)
        else:
            b.set_commands(1.5, headings)
        b.step(25)
        steps += 25
    el, cpu = time.perf_counter() - t0, time.thread_time() - c0
    return steps * worlds * 12 / el, steps * worlds * 12 / cpu


class LaneSweep:
    """Commands of a search over coop_search: each red vehicle sweeps a north-south lane at 2 m/s.

    Every vehicle heads north until it is 40 m from the top edge, then south
    until 40 m from the bottom, and so on, drifting 40 m east or west at
    every turn to stay on its 200 m strip; the blue threats stay moored
    (speed 0). The swaths sweep new cells and revisit old ones, and the
    vehicles meet the obstacles and one another on sonar, as the designed
    trees' vehicles do.
    """

    def __init__(self, batch):
        sc = batch.scenario
        self.area = sc.area
        red = np.array([v.team == sc.teams[0] for v in sc.vehicles])
        self.red = np.broadcast_to(red, (batch.num_worlds, batch.num_vehicles))
        self.north = np.ones((batch.num_worlds, batch.num_vehicles), dtype=bool)
        self.target_x = np.asarray(batch.states()["x"]).copy()

    def commands(self, states):
        x, y = states["x"], states["y"]
        a = self.area
        turn = (self.north & (y > a.y_max - 40.0)) | (~self.north & (y < a.y_min + 40.0))
        self.north ^= turn
        self.target_x = np.clip(self.target_x + np.where(turn, 40.0, 0.0) * np.where(self.north, 1.0, -1.0),
                                a.x_min + 30.0, a.x_max - 30.0)
        lane = np.where(self.north, math.pi / 2, -math.pi / 2)
        heading = lane - np.where(self.north, 1.0, -1.0) * np.clip(0.02 * (self.target_x - x), -0.6, 0.6)
        speed = np.where(self.red, 2.0, 0.0)
        return speed, np.where(self.red, heading, 0.0)


def measure_rollout_world(worlds=ROLLOUT_WORLDS, seconds=4.0, mode="step only"):
    """(vehicle-steps per wall second, per CPU second) of coop_search stepped as the fitness rollouts step it."""
    b = auv_world.Batch(COOP, seeds=list(range(worlds)), dt=ROLLOUT_DT)
    sweep = LaneSweep(b)
    ticks = 0
    elapsed = cpu = 0.0
    V = b.num_vehicles
    try:                                  # a baseline build may lack trimmed contacts and the coverage view
        b.contacts(trim=True)
        trimmed = True
    except TypeError:
        trimmed = False
    view = getattr(b, "coverage_view", b.coverage)
    while elapsed < seconds:
        states = b.states()              # the commands come from the states; only mode's reads are timed
        speed, heading = sweep.commands(states)
        t0, c0 = time.perf_counter(), time.thread_time()
        if mode == "rollout loop":
            b.states()
            b.contacts(trim=True) if trimmed else b.contacts()
            b.coverage_fractions()
            if ticks % 5 == 0:
                view()
        b.set_commands(speed, heading)
        b.step(ROLLOUT_STEPS)
        elapsed += time.perf_counter() - t0
        cpu += time.thread_time() - c0
        ticks += 1
    steps = ticks * ROLLOUT_STEPS * worlds * V
    return steps / elapsed, steps / cpu


def baseline_trial(baseline, worlds, seconds, sensors, mode, world="default"):
    """(wall rate, CPU rate) of one measure_batch (or, world "coop_search", measure_rollout_world) trial of the
    build in `baseline`, in a child process."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(baseline), os.environ.get("PYTHONPATH", "")]))
    spec = "%s,%d,%g,%d,%s" % (world, worlds, seconds, sensors, mode)
    out = subprocess.run([sys.executable, __file__, "--trial", spec],
                         env=env, check=True, capture_output=True, text=True).stdout.split()
    if pathlib.Path(out[2]).parent.resolve() != pathlib.Path(baseline).resolve():
        sys.exit("--baseline %s: the trial imported %s instead" % (baseline, out[2]))
    return float(out[0]), float(out[1])


def trial_main(spec):
    """--trial: one measure_batch trial of whichever auv_world comes first on the path; prints both rates."""
    world, worlds, seconds, sensors, mode = spec.split(",", 4)
    if world == "coop_search":
        rate, cpu_rate = measure_rollout_world(int(worlds), float(seconds), mode)
    else:
        rate, cpu_rate = measure_batch(int(worlds), float(seconds), bool(int(sensors)), mode)
    print(rate, cpu_rate, auv_world.__file__)


def load_average():
    return "load average %.1f (%d cores)" % (os.getloadavg()[0], os.cpu_count())


def bench_batch(worlds=64, seconds=4.0, trials=3, baseline=None):
    print("== batch: %d worlds x 12 vehicles (default.yaml), dt 0.02 s, one thread; %s"
          % (worlds, load_average()))
    if baseline is not None:
        print("  baseline: the auv_world in %s, trials alternating with this build's" % baseline)
    for label, sensors in (("sonar + coverage on", True), ("physics only", False)):
        for mode in ("step only", "rollout loop"):
            rates, cpu_rates, base_cpu, paired = [], [], [], []
            for _ in range(trials):
                rate, cpu_rate = measure_batch(worlds, seconds, sensors, mode)
                rates.append(rate)
                cpu_rates.append(cpu_rate)
                if baseline is not None:
                    base_cpu.append(baseline_trial(baseline, worlds, seconds, sensors, mode)[1])
                    paired.append(cpu_rate / base_cpu[-1])
            line = "  %-20s %-13s %6.2f M vehicle-steps/s, %6.2f M per CPU second (best of %d; %.0fx real time " \
                   "per vehicle)" % (label, mode, max(rates) / 1e6, max(cpu_rates) / 1e6, trials,
                                     max(rates) * 0.02 / (worlds * 12))
            if baseline is not None:
                line += "; baseline %.2f M per CPU second, ratio %.2f (best / best), %.2f (median of pairs)" % (
                    max(base_cpu) / 1e6, max(cpu_rates) / max(base_cpu), float(np.median(paired)))
            print(line)
            if sensors and mode == "step only":
                best = max(cpu_rates)
                print("  %-34s target >= 20 M per CPU second (issue 'Fitness throughput'): %s"
                      % ("", "met" if best >= 20e6 else "MISSED"))
    print("  the fitness rollouts' world: coop_search.yaml, %d worlds x 8 vehicles, dt %g s, %d steps per tick; %s"
          % (ROLLOUT_WORLDS, ROLLOUT_DT, ROLLOUT_STEPS, load_average()))
    for mode in ("step only", "rollout loop"):
        rates, cpu_rates, base_cpu, paired = [], [], [], []
        for _ in range(trials):
            rate, cpu_rate = measure_rollout_world(ROLLOUT_WORLDS, seconds, mode)
            rates.append(rate)
            cpu_rates.append(cpu_rate)
            if baseline is not None:
                base_cpu.append(baseline_trial(baseline, ROLLOUT_WORLDS, seconds, True, mode, "coop_search")[1])
                paired.append(cpu_rate / base_cpu[-1])
        line = "  %-20s %-13s %6.2f M vehicle-steps/s, %6.2f M per CPU second (best of %d)" % (
            "sonar + coverage on", mode, max(rates) / 1e6, max(cpu_rates) / 1e6, trials)
        if baseline is not None:
            line += "; baseline %.2f M per CPU second, ratio %.2f (best / best), %.2f (median of pairs)" % (
                max(base_cpu) / 1e6, max(cpu_rates) / max(base_cpu), float(np.median(paired)))
        print(line)
    print("  after the section: %s" % load_average())


# ------------------------------------------------------------------------------ node
def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid):
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks


def run_node(env, rtf, wall, subscribe=False):
    """Runs fleet_sim on default.yaml for `wall` seconds; returns (achieved
    factor, cpu %, behind warnings)."""
    cmd = ["rosrun", "auv_dynamics_cpp", "fleet_sim", "__name:=fleet_sim_bench", "_scenario:=" + DEFAULT,
           "_real_time_factor:=%g" % rtf, "_report_period:=0"]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sub = None
    if subscribe:
        sub = subprocess.Popen([sys.executable, __file__, "--subscriber"], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    c0, t0 = cpu_seconds(p.pid), time.time()
    time.sleep(wall)
    c1, t1 = cpu_seconds(p.pid), time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=20)
    if sub is not None:
        sub.send_signal(signal.SIGINT)
        sub.wait(timeout=20)
    m = re.search(r"wall: real-time factor ([0-9.]+), cpu", out)
    achieved = float(m.group(1)) if m else float("nan")
    m2 = re.search(r"cpu [0-9]+ %, ([0-9]+) times behind", out)
    behind = int(m2.group(1)) if m2 else -1
    return achieved, 100.0 * (c1 - c0) / (t1 - t0), behind


def subscriber_main():
    """Helper process for --subscriber: subscribes to every topic of default.yaml."""
    import rospy
    from nav_msgs.msg import OccupancyGrid, Odometry

    from auv_dynamics_cpp.msg import ContactArray, FleetState, VehicleStatus, WorldEvent

    rospy.init_node("bench_subscriber", anonymous=True, disable_signals=False)
    names = [v.name for v in auv_world.load_scenario(DEFAULT).vehicles]
    subs = []
    for n in names:
        subs.append(rospy.Subscriber("/%s/odom" % n, Odometry, lambda m: None))
        subs.append(rospy.Subscriber("/%s/contacts" % n, ContactArray, lambda m: None))
        subs.append(rospy.Subscriber("/%s/status" % n, VehicleStatus, lambda m: None))
    subs.append(rospy.Subscriber("/fleet/state", FleetState, lambda m: None))
    subs.append(rospy.Subscriber("/fleet/events", WorldEvent, lambda m: None))
    subs.append(rospy.Subscriber("/fleet/coverage", OccupancyGrid, lambda m: None))
    rospy.spin()


def bench_node(wall=6.0):
    print("== node: fleet_sim, default.yaml (12 vehicles), dt 0.02 s (50 Hz)")
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port, ROS_HOSTNAME="127.0.0.1")
    core = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        import rosgraph
        master = rosgraph.Master("/bench", master_uri=env["ROS_MASTER_URI"])
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                master.getPid()
                break
            except Exception:
                time.sleep(0.2)
        fmax, cpu, _ = run_node(env, 0, wall)
        print("  as fast as possible, no subscribers : real-time factor %7.1f, cpu %5.1f %%" % (fmax, cpu))
        fsub, cpus, _ = run_node(env, 0, wall, subscribe=True)
        print("  as fast as possible, all topics subscribed (Python): real-time factor %7.1f, node cpu %5.1f %%"
              % (fsub, cpus))
        best = None
        for rtf in (20.0, 50.0, 100.0, 200.0, 400.0, 800.0):
            if rtf > fmax:
                break
            got, cpu, behind = run_node(env, rtf, wall)
            ok = abs(got - rtf) <= 0.02 * rtf and behind == 0
            best = rtf if ok else best
            print("  requested %6.1f x: achieved %7.1f x, cpu %5.1f %%  %s"
                  % (rtf, got, cpu, "sustained" if ok else "NOT sustained (more than 2 % short)"))
        print("  highest requested factor sustained: %s x" % best)
        got, cpu, behind = run_node(env, 20.0, wall, subscribe=True)
        print("  requested   20.0 x with all topics subscribed: achieved %7.1f x, node cpu %5.1f %%" % (got, cpu))
    finally:
        os.killpg(core.pid, signal.SIGINT)
        core.wait(timeout=30)


# ------------------------------------------------------------------------------- rk4
ONE_VEHICLE = """name: one
time_budget: 600
dt: 0.02
area: {x_min: -5000, x_max: 5000, y_min: -5000, y_max: 5000}
control: {command_timeout: 0%s}
teams:
  red:
    vehicles:
      - {start: [0, 0, 0], speed: 1.5}
"""


def closed_loop_track(path, dt, seconds=600.0, sample=0.4):
    """A 600 s manoeuvre: speed and heading set-points change every 30 s."""
    b = auv_world.Batch(path, seeds=[1], dt=dt, sensors=False, coverage=False)
    per = int(round(sample / dt))
    xs, ys = [], []
    rng = np.random.default_rng(5)
    plan = [(rng.uniform(0.8, 2.4), rng.uniform(-math.pi, math.pi)) for _ in range(int(seconds // 30))]
    for k in range(int(round(seconds / sample))):
        t = k * sample
        speed, heading = plan[int(t // 30)]
        b.set_commands(speed, heading)
        b.step(per)
        s = b.states()
        xs.append(s["x"][0, 0])
        ys.append(s["y"][0, 0])
    return np.array(xs), np.array(ys)


def bench_rk4():
    print("== rk4: closed-loop 600 s manoeuvre (set-points change every 30 s), deviation from dt = 0.02 s")
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "one.yaml")
        with open(path, "w") as f:
            f.write(ONE_VEHICLE % "")
        x0, y0 = closed_loop_track(path, 0.02)
        travelled = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x0), np.diff(y0)))])
        total = travelled[-1]
        largest = None
        for dt in (0.04, 0.05, 0.08, 0.1, 0.2, 0.4):
            x, y = closed_loop_track(path, dt)
            dev = np.hypot(x - x0, y - y0)
            rel = dev.max() / total
            ok = rel <= 0.01
            if ok:
                largest = dt
            print("  dt %.2f s: max deviation %7.2f m over a %.0f m path = %6.3f %%  %s"
                  % (dt, dev.max(), total, 100 * rel, "within 1 %" if ok else "outside 1 %"))
        print("  largest step within 1 %%: %s s (heading loop runs every step once dt > 0.04 s)" % largest)


# ------------------------------------------------------------------------ controller
def step_metrics(t, y, y0, y1):
    amp = y1 - y0
    rel = (y - y0) / amp
    overshoot = max(0.0, 100.0 * (rel.max() - 1.0))
    outside = np.nonzero(np.abs(y - y1) > 0.05 * abs(amp))[0]
    settle = t[outside[-1]] if len(outside) else 0.0
    return overshoot, settle


def controller_run(d, control, kind, a0, a1, seconds=80.0):
    path = os.path.join(d, "c.yaml")
    with open(path, "w") as f:
        f.write(ONE_VEHICLE.replace("speed: 1.5", "speed: %g" % (a0 if kind == "speed" else 1.5)) % control)
    b = auv_world.Batch(path, seeds=[1], sensors=False, coverage=False)
    if kind == "speed":
        b.set_commands(a0, 0.0)
        b.step(1000)  # settle 20 s at a0
        b.set_commands(a1, 0.0)
    else:
        b.set_commands(1.5, math.radians(a1))
    t, y = [], []
    for k in range(int(seconds / 0.02)):
        b.step(1)
        s = b.states()
        t.append((k + 1) * 0.02)
        y.append(s["u"][0, 0] if kind == "speed" else math.degrees(s["yaw"][0, 0]))
    t, y = np.array(t), np.array(y)
    tail = y[t > seconds - 20.0]
    return step_metrics(t, y, a0, a1), (tail.max() - tail.min())


def bench_controller():
    print("== controller: paper gains, speed steps (m/s) and heading steps at 1.5 m/s (deg)")
    with tempfile.TemporaryDirectory() as d:
        print("  speed loop period | 0->1.5 os/ts | 1.0->1.2 os/ts | 1.5->1.6 os/ts | 0.5->1.0 os/ts")
        for period in (0.1, 0.2, 0.4, 0.8):
            cells = []
            for a0, a1 in ((0.0, 1.5), (1.0, 1.2), (1.5, 1.6), (0.5, 1.0)):
                (os_, ts), _ = controller_run(d, ", speed_period: %g" % period, "speed", a0, a1)
                cells.append("%5.1f%% %5.1fs" % (os_, ts))
            print("  %17.2f | %s" % (period, " | ".join(cells)))
        print("  heading loop (period, lead) | 10 deg os/ts | 30 deg os/ts | 90 deg os/ts | last-20 s swing at 30 deg")
        for period, lead in ((0.04, 0.0), (0.1, 0.0), (0.02, 1.75), (0.04, 1.75), (0.1, 1.75)):
            cells = []
            swing30 = 0.0
            for deg in (10.0, 30.0, 90.0):
                (os_, ts), swing = controller_run(
                    d, ", heading_period: %g, heading_rate_lead: %g" % (period, lead), "heading", 0.0, deg, 60.0)
                cells.append("%6.1f%% %5.1fs" % (os_, ts))
                if deg == 30.0:
                    swing30 = swing
            print("  %8.2f s, lead %4.2f s     | %s | %.2f deg" % (period, lead, " | ".join(cells), swing30))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="batch,node,rk4,controller")
    ap.add_argument("--baseline", type=pathlib.Path, metavar="DIR",
                    help="a directory with another build's auv_world module: batch trials alternate with it")
    ap.add_argument("--subscriber", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--trial", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.subscriber:
        subscriber_main()
        return
    if args.trial:
        trial_main(args.trial)
        return
    if args.baseline is not None and not any(args.baseline.glob("auv_world*.so")):
        ap.error("--baseline %s: no auv_world*.so in that directory" % args.baseline)
    sections = args.only.split(",")
    if "batch" in sections:
        bench_batch(baseline=args.baseline)
    if "node" in sections:
        bench_node()
    if "rk4" in sections:
        bench_rk4()
    if "controller" in sections:
        bench_controller()


if __name__ == "__main__":
    main()
