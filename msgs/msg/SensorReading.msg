# One reading of one of the robot's three range sensors. A robot driver
# publishes one reading per sensor per decision step.

# What the sensor sees (field `kind`).
uint8 EMPTY=0   # nothing within max_range
uint8 WALL=1    # the first object along the line of sight is a wall
uint8 TARGET=2  # the first object along the line of sight is a target

# stamp: when the reading was taken. frame_id: which sensor, exactly one of
# "left" (heading -45 deg), "ahead" (heading) or "right" (heading +45 deg).
std_msgs/Header header

# The decision step this reading belongs to; the same for all three sensors.
uint64 step

# EMPTY, WALL or TARGET.
uint8 kind

# Number of free cells between the robot and the object (0 = adjacent; along
# a diagonal it counts diagonal cells). NaN when kind is EMPTY; otherwise
# finite, >= 0 and <= max_range.
float32 distance

# How far the sensor sees, in cells; objects beyond it read as EMPTY.
float32 max_range
