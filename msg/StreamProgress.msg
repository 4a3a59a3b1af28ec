# One arm's progress along its trajectory in a phase where both grippers hold the object, sent with
# every command of the stream (100 Hz) on dualgrasp/stream_progress/<side>: the other arm's stream
# never commands more than controller/pace_lead seconds ahead of it (dualgrasp.robot.pacing).
std_msgs/Header header     # stamp: when it was sent (ROS time)
uint32 sequence            # the phase's M1 sequence number
float64 progress           # the trajectory time commanded now [s after the phase's start stamp]
