cmake_minimum_required(VERSION 3.10)
project(bt_synth_py)

find_package(catkin REQUIRED)

# The Python package (src/bt_synth) and its console command bt-synth are
# installed into the project venv by scripts/setup.sh (pip install -e).
catkin_package()
