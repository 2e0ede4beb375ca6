cmake_minimum_required(VERSION 3.10)
project(auv_dynamics_cpp)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Release even when a caller passes nothing; -O3 for the physics hot loops.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
# -ffp-contract=off: no fused multiply-add, so the SIMD and scalar physics
# give the same bits on every x86-64 (see include/auv_dynamics_cpp/lane_math.hpp).
# -Wno-psabi: the 32-byte vectors of lane_math.hpp only cross inlined calls.
add_compile_options(-Wall -Wextra -ffp-contract=off -Wno-psabi)

find_package(catkin REQUIRED COMPONENTS
  roscpp std_msgs std_srvs geometry_msgs nav_msgs visualization_msgs rosgraph_msgs tf2_msgs message_generation)
find_package(Eigen3 REQUIRED)
find_package(yaml-cpp REQUIRED)

add_message_files(FILES
  VehicleCommand.msg Contact.msg ContactArray.msg VehicleStatus.msg FleetState.msg WorldEvent.msg)
add_service_files(FILES Reset.srv Strike.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES auv_world_core
  CATKIN_DEPENDS message_runtime std_msgs geometry_msgs nav_msgs visualization_msgs)

# ROS-free core: model, controllers, scenario, sensors, coverage, world, batch.
add_library(auv_world_core STATIC
  src/scenario.cpp src/coverage.cpp src/lanes.cpp src/world.cpp src/batch.cpp)
set_target_properties(auv_world_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(auv_world_core PUBLIC include ${EIGEN3_INCLUDE_DIR} ${YAML_CPP_INCLUDE_DIR})
target_link_libraries(auv_world_core PUBLIC ${YAML_CPP_LIBRARIES} pthread)

# ROS node.
add_executable(fleet_sim src/fleet_sim_node.cpp)
target_include_directories(fleet_sim PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(fleet_sim auv_world_core ${catkin_LIBRARIES})
add_dependencies(fleet_sim ${PROJECT_NAME}_generate_messages_cpp)

# pybind11 batch module, importable as `auv_world` from the devel space.
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(auv_world src/python_module.cpp)
target_link_libraries(auv_world PRIVATE auv_world_core)
set_target_properties(auv_world PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_PYTHON_DESTINATION})
install(TARGETS auv_world LIBRARY DESTINATION ${CATKIN_GLOBAL_PYTHON_DESTINATION})
install(TARGETS fleet_sim RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY scenarios DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_remus_model test/test_remus_model.cpp)
  target_link_libraries(test_remus_model auv_world_core)
  catkin_add_gtest(test_world test/test_world.cpp)
  target_link_libraries(test_world auv_world_core)
  target_compile_definitions(test_world PRIVATE
    AUV_SCENARIO_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenarios")
  catkin_add_gtest(test_scenario test/test_scenario.cpp)
  target_link_libraries(test_scenario auv_world_core)
  target_compile_definitions(test_scenario PRIVATE
    AUV_SCENARIO_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenarios")

  # The rostest launch files live in the repository's tests/rostest/. They are
  # copied into the build tree so that add_rostest derives distinct result
  # names from them (it names results after the path below the package).
  find_package(rostest REQUIRED)
  get_filename_component(AUV_ROSTEST_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../../tests/rostest ABSOLUTE)
  file(GLOB AUV_ROSTESTS ${AUV_ROSTEST_DIR}/sim_*.test)
  foreach(t ${AUV_ROSTESTS})
    get_filename_component(n ${t} NAME)
    configure_file(${t} ${PROJECT_BINARY_DIR}/rostest/${n} COPYONLY)
    add_rostest(${PROJECT_BINARY_DIR}/rostest/${n} DEPENDENCIES fleet_sim)
  endforeach()
endif()
