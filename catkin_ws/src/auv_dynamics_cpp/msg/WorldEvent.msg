uint8 COLLISION=0
uint8 OUT_OF_BOUNDS=1
uint8 DETECTION=2
uint8 CLASSIFICATION=3
uint8 STRIKE=4
uint8 HIT=5
uint8 DESTROYED=6

std_msgs/Header header
uint8 type
string vehicle     # vehicle the event happened to or was caused by
string other       # the other party (obstacle index, target vehicle), may be empty
float64 x          # m, ENU
float64 y
float64 value      # type-specific: survival probability after a hit, contact kind, ...
