# What one tick of one vehicle's tree showed.
# Status codes are BehaviorTree.CPP's: IDLE=0 RUNNING=1 SUCCESS=2 FAILURE=3 SKIPPED=4.
# A node ticked in this tick shows the status it returned (the root: what the tree returned), a
# node not ticked its status after the tick. BT.CPP resets completed nodes to IDLE, so the statuses
# *after* a tick that completed the root would all be IDLE; these keep what ran, as Groot2 shows it.
uint8 IDLE=0
uint8 RUNNING=1
uint8 SUCCESS=2
uint8 FAILURE=3
uint8 SKIPPED=4

std_msgs/Header header
string vehicle
uint64 tick
string tree_id
bool ticked        # false: the vehicle was not ticked (stale odometry or disabled); statuses repeat its last tick
uint16[] uids      # node uids in depth-first order (as in the published XML)
uint8[] statuses   # one per uid
