cmake_minimum_required(VERSION 3.10)
project(auv_bt_exec)

find_package(catkin REQUIRED COMPONENTS std_msgs message_generation)

add_message_files(FILES BTStatus.msg)
generate_messages(DEPENDENCIES std_msgs)

# The Python package (src/auv_bt_exec) is installed into the project venv by
# scripts/setup.sh (pip install -e), not by catkin_python_setup.
catkin_package(CATKIN_DEPENDS message_runtime std_msgs)
