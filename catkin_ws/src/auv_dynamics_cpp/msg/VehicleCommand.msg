# Set-points for one vehicle, in ENU (REP 103). The simulator holds a command
# for at most 1 s of sim time, then stops the vehicle.
std_msgs/Header header
float64 speed      # surge speed set-point, m/s
float64 heading    # yaw set-point, rad, counter-clockwise from +x
float64 depth      # depth set-point, m (positive down)
