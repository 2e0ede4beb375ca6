cmake_minimum_required(VERSION 3.10)
project(auv_bt_exec)

find_package(catkin REQUIRED COMPONENTS std_msgs message_generation)

# src/auv_bt_exec holds the executive's ROS-free modules; catkin_python_setup joins them with the
# generated messages (devel space) into one auv_bt_exec package. scripts/setup.sh also installs it
# into the project venv (pip install -e, from pyproject.toml).
catkin_python_setup()

add_message_files(FILES BTStatus.msg)
generate_messages(DEPENDENCIES std_msgs)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs)

catkin_install_python(PROGRAMS scripts/bt_executive test/exec_closed_loop_check.py test/exec_strike_check.py
  test/exec_namespace_check.py
  test/exec_faults_check.py
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Launch files live in the repository's tests/rostest/ (exec_*.test), copied into the build
  # tree so that add_rostest names the results after them.
  find_package(rostest REQUIRED)
  get_filename_component(EXEC_ROSTEST_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../../tests/rostest ABSOLUTE)
  file(GLOB EXEC_ROSTESTS ${EXEC_ROSTEST_DIR}/exec_*.test)
  foreach(t ${EXEC_ROSTESTS})
    get_filename_component(n ${t} NAME)
    configure_file(${t} ${PROJECT_BINARY_DIR}/rostest/${n} COPYONLY)
    add_rostest(${PROJECT_BINARY_DIR}/rostest/${n})
  endforeach()
endif()
