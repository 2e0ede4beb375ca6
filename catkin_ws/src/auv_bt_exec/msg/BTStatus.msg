# Statuses of every node of one vehicle's tree after one tick.
# Status codes are BehaviorTree.CPP's: IDLE=0 RUNNING=1 SUCCESS=2 FAILURE=3 SKIPPED=4.
uint8 IDLE=0
uint8 RUNNING=1
uint8 SUCCESS=2
uint8 FAILURE=3
uint8 SKIPPED=4

std_msgs/Header header
string vehicle
uint64 tick
string tree_id
uint16[] uids      # node uids in depth-first order (as in the published XML)
uint8[] statuses   # one per uid
