# The robot has halted and raises a beacon: a situation that needs a human.
# Published once when the robot stops acting; no Move follows it.

# Why the robot halted (field `reason`).
uint8 MISSION_COMPLETE=0  # every target has been captured
uint8 STUCK=1             # the robot makes no progress (e.g. it dithers)
uint8 SENSOR_TIMEOUT=2    # sensor readings stopped arriving in time
uint8 OPERATOR_HALT=3     # an operator asked the robot to stop
uint8 FAULT=4             # an internal error

# stamp: when the beacon was raised.
std_msgs/Header header

# The last decision step the robot took (0 if none).
uint64 step

# MISSION_COMPLETE, STUCK, SENSOR_TIMEOUT, OPERATOR_HALT or FAULT.
uint8 reason

# Human-readable explanation; may be empty.
string detail
