# What happened when the robot carried out a move. A robot driver publishes
# exactly one Outcome per Move it carried out.

# Results (field `result`).
uint8 NOTHING=0    # the move neither captured a target nor collided
uint8 CAPTURE=1    # moving ahead captured the target in the cell in front
uint8 COLLISION=2  # moving ahead ran into a wall; the robot stayed put

# stamp: when the move was completed.
std_msgs/Header header

# The step whose move caused this outcome (Move.step).
uint64 step

# NOTHING, CAPTURE or COLLISION.
uint8 result

# Targets still in the world after this move; -1 when the robot cannot know.
int32 targets_remaining
