# One sonar contact as seen by one vehicle.
uint8 UNKNOWN=0
uint8 OBSTACLE=1
uint8 FRIEND=2
uint8 ENEMY=3

string id            # obstacle index or vehicle name of the contact
uint8 kind           # UNKNOWN until held for the classification dwell
float64 range        # m
float64 bearing      # rad, absolute (ENU), from the observer to the contact
float64 x            # m, ENU
float64 y            # m, ENU
float64 radius       # m (obstacles; 0 for vehicles)
float64 held_time    # s the contact has been held continuously
