std_msgs/Header header
string name                  # <team>_<k>
string team                  # red / blue
bool alive
float64 survival_probability # v in [0, 1] (paper Eq. 2)
uint32 capacity              # strikes left
float64 energy               # fraction of battery left, [0, 1]
