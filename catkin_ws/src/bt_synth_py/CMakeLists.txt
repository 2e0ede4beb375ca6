cmake_minimum_required(VERSION 3.10)
project(bt_synth_py)

find_package(catkin REQUIRED COMPONENTS actionlib_msgs std_msgs message_generation)

# The Python package (src/bt_synth) and its console command bt-synth are
# installed into the project venv by scripts/setup.sh (pip install -e).
# catkin generates the Synthesize action's messages (devel space: bt_synth_py.msg),
# which the bt_synthesizer node serves.
add_action_files(FILES Synthesize.action)
generate_messages(DEPENDENCIES actionlib_msgs std_msgs)

catkin_package(CATKIN_DEPENDS actionlib_msgs message_runtime std_msgs)

catkin_install_python(PROGRAMS scripts/bt_synthesizer test/synth_node_check.py test/synth_reconstruct_check.py
  test/synth_mission_check.py
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Launch files live in the repository's tests/rostest/ (synth_*.test), copied into the build
  # tree so that add_rostest names the results after them.
  find_package(rostest REQUIRED)
  get_filename_component(SYNTH_ROSTEST_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../../tests/rostest ABSOLUTE)
  file(GLOB SYNTH_ROSTESTS ${SYNTH_ROSTEST_DIR}/synth_*.test)
  foreach(t ${SYNTH_ROSTESTS})
    get_filename_component(n ${t} NAME)
    configure_file(${t} ${PROJECT_BINARY_DIR}/rostest/${n} COPYONLY)
    add_rostest(${PROJECT_BINARY_DIR}/rostest/${n})
  endforeach()
endif()
