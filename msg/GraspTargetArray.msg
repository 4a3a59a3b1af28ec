# The graspable objects found in one image. Latched on /dualgrasp/targets.
# header.stamp = stamp of the image the positions were computed from; header.frame_id = "base".
Header header
string mode                       # "paper" or "improved" (see config/perception.yaml)
int32 selected                    # index of the selected target (Eq. 11), -1 if none selected
GraspTarget[] targets
