# One fiducial marker seen in one image.
#
# Frames: pixel coordinates are in the image of the camera_info the detector used (u right,
# v down, origin at the centre of the top-left pixel). The pose is of the marker frame in the
# camera optical frame (header.frame_id of the array: x right, y down, z forward).
# Marker frame: origin at the marker centre, x from the marker's left edge to its right edge
# as printed, y from its bottom edge to its top edge, z out of the printed face.
#
# Corner order (every backend): top-left, top-right, bottom-right, bottom-left of the marker
# as printed, i.e. object points (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2), the
# order OpenCV's SOLVEPNP_IPPE_SQUARE expects.

int32 id                          # marker id within its family
string family                     # e.g. "tag36h11" (AprilTag) or "DICT_APRILTAG_36h11" (ArUco)
float64 size                      # black-square edge length used for PnP [m]
float64[8] corners                # u0 v0 u1 v1 u2 v2 u3 v3 as detected (distorted image) [px]
float64[8] corners_undistorted    # the same corners in the ideal pinhole image (K, no D) [px]
float64[2] center                 # marker centre (u, v), intersection of the diagonals, raw image [px]
float64[2] center_undistorted     # marker centre in the ideal pinhole image [px]
# Marker pose in the camera optical frame [m, unit quaternion x y z w]. Covariance: 6x6
# row-major over (x, y, z, rot_x, rot_y, rot_z) [m^2, rad^2], rotations about the camera axes,
# propagated from the corner noise through the PnP Jacobian.
geometry_msgs/PoseWithCovariance pose
float64 reprojection_error        # RMS corner reprojection error of the chosen PnP solution [px]
float64 reprojection_error_alt    # the same for the other IPPE solution [px]
bool ambiguous                    # true when the two IPPE solutions fit about equally well
float64 decision_margin           # AprilTag decision margin (0 for ArUco)
int32 hamming                     # bits corrected by the decoder
