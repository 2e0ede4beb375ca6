"""auv-bt executive: ticks Groot XML trees against the fleet topics.

The executive itself arrives with a later issue; this package already owns the
BTStatus message it will publish.
"""
