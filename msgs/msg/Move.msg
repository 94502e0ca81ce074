# The move the robot makes at one decision step. A robot driver subscribes to
# these and carries out each one once.

# Moves (field `move`).
uint8 LEFT=0   # turn 45 deg to the left, in place
uint8 AHEAD=1  # advance one cell along the heading (diagonally on a diagonal)
uint8 RIGHT=2  # turn 45 deg to the right, in place

# stamp: when the move was decided. frame_id: free, usually empty.
std_msgs/Header header

# The decision step this move answers: the step of the SensorReadings it was
# computed from.
uint64 step

# LEFT, AHEAD or RIGHT.
uint8 move
