# One controller's sign of life for the other (main <-> auxiliary), published at
# controller/heartbeat_rate on dualgrasp/heartbeat/main and dualgrasp/heartbeat/aux. A peer silent
# longer than controller/peer_timeout during a phase makes the other stop its arm (issue 17).
std_msgs/Header header     # stamp: when it was sent (ROS time)
string node                # "main" | "aux"
uint32 count               # +1 per beat
string phase               # the phase running now ('' when idle)
uint32 motion_sequence     # its M1 sequence number (0 when idle)
bool holding               # the phase moves the object held by both grippers
string task                 # main: what it runs ('grasp', 'release', 'move_to_start'; '' idle: between the
                            # phases of a goal the phase is '' but the task is not)
string peer_lost            # aux: its main fell silent while busy (which goal / phase; '' none), kept
                            # until the next M1 it accepts: a restarted main reads what was interrupted
