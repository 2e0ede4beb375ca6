cmake_minimum_required(VERSION 3.10)
project(auv_dynamics_cpp)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(catkin REQUIRED COMPONENTS
  roscpp std_msgs std_srvs geometry_msgs nav_msgs visualization_msgs rosgraph_msgs message_generation)

add_message_files(FILES
  VehicleCommand.msg Contact.msg ContactArray.msg VehicleStatus.msg FleetState.msg WorldEvent.msg)
generate_messages(DEPENDENCIES std_msgs geometry_msgs)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs geometry_msgs nav_msgs visualization_msgs)
