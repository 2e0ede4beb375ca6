#!/usr/bin/env bash
# Idempotent setup for a fresh Debian 12 machine: Debian packages (ROS 1 among
# them), the project venv, the pinned Python dependencies, the project's Python
# packages and the catkin workspace. A second run with nothing changed only
# checks stamps and lets catkin_make find nothing to rebuild.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"

# Every command and Python module the scripts, launch files and tests use comes from one of these
# or from a package they depend on; tests/python/test_setup_packages.py checks that from the code.
apt_packages=(
  ros-base-dev catkin rosbash python3-rostest python3-rosbag python3-roslaunch python3-rospy
  python3-rosgraph python3-std-msgs python3-catkin-pkg
  libnav-msgs-dev libgeometry-msgs-dev libvisualization-msgs-dev libsensor-msgs-dev
  libros-rosgraph-msgs-dev libstd-srvs-dev libtf2-msgs-dev python3-tf2-msgs
  python3-nav-msgs python3-geometry-msgs python3-sensor-msgs python3-visualization-msgs
  python3-rosgraph-msgs python3-std-srvs
  libeigen3-dev pybind11-dev libgtest-dev libyaml-cpp-dev
  python3-venv python3-dev python3-yaml python3-setuptools build-essential cmake
  python3-zmq
  rviz
  clang-format
  python3-actionlib python3-actionlib-msgs libactionlib-msgs-dev ros-actionlib-msgs
)
missing=()
for p in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The python3 first on PATH may be a pyenv build that cannot see Debian's
# rospy, so the venv is always made from /usr/bin/python3.
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
py=.venv/bin/python

stamp_of() { cat "$@" | sha256sum | cut -d' ' -f1; }
req_stamp=$(stamp_of requirements.txt)
if [ "$(cat .venv/.req-stamp 2>/dev/null)" != "$req_stamp" ]; then
  echo "setup: installing pinned Python dependencies"
  $py -m pip install -q --disable-pip-version-check -r requirements.txt 2>&1 | { grep -v "^WARNING: Location" || true; }
  echo "$req_stamp" > .venv/.req-stamp
fi

pkg_files=(catkin_ws/src/bt_synth_py/pyproject.toml catkin_ws/src/auv_bt_exec/pyproject.toml)
pkg_stamp=$(stamp_of "${pkg_files[@]}")
if [ "$(cat .venv/.pkg-stamp 2>/dev/null)" != "$pkg_stamp" ]; then
  echo "setup: installing the project's Python packages (editable)"
  $py -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
    -e catkin_ws/src/bt_synth_py -e catkin_ws/src/auv_bt_exec 2>&1 | { grep -v "^WARNING: Location" || true; }
  echo "$pkg_stamp" > .venv/.pkg-stamp
fi

echo "setup: building the catkin workspace"
export PATH="$top/.venv/bin:$PATH"
cd catkin_ws
catkin_make -DPYTHON_EXECUTABLE="$top/.venv/bin/python" -DCMAKE_BUILD_TYPE=Release -j2 >"$top/.venv/catkin_make.log" 2>&1 || {
  tail -n 60 "$top/.venv/catkin_make.log"; echo "setup: catkin_make failed (full log: .venv/catkin_make.log)"; exit 1; }
echo "setup: ready (source env.sh for bt-synth and the ROS workspace)"
