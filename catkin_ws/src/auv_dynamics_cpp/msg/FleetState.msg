# Aggregate state of every vehicle, one entry per vehicle in scenario order.
std_msgs/Header header
string[] names
geometry_msgs/Pose2D[] poses   # x, y (m, ENU), theta = yaw (rad)
float64[] speeds               # surge speed, m/s
VehicleStatus[] statuses
string[] teams                 # team names, same order as coverage
float64[] coverage             # covered fraction of the area per team
