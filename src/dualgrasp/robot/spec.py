"""Baxter's constants, in one place (pure: no rospy): sides, joint names, ROS names, message
constants and the electric gripper's geometry.

Sources: Baxter SDK 1.2.0 (baxter_interface, baxter_core_msgs, baxter_common's URDF and
rethink_electric_gripper.xacro), as collected in ``shared/docs/baxter-sdk-facts.md``. Every
other module takes these names from here instead of retyping them.

Topic and service names are relative (``robot/joint_states``): they resolve to Baxter's absolute
names in the root namespace and follow a node's namespace when one is pushed.
"""
from __future__ import annotations

from typing import List

__all__ = [
    "SIDES",
    "ARM_JOINT_SUFFIXES",
    "check_side",
    "other_side",
    "arm_joint_names",
    "finger_joint_names",
    "JOINT_STATES_TOPIC",
    "ROBOT_STATE_TOPIC",
    "limb_namespace",
    "gripper_namespace",
    "ik_service_name",
    "BASE_FRAME",
    "HAND_CAMERA",
    "hand_camera_image_topic",
    "hand_camera_info_topic",
    "POSITION_MODE",
    "VELOCITY_MODE",
    "TORQUE_MODE",
    "RAW_POSITION_MODE",
    "SEED_AUTO",
    "SEED_USER",
    "SEED_CURRENT",
    "SEED_NS_MAP",
    "RESULT_INVALID",
    "ESTOP_BUTTON_UNPRESSED",
    "ESTOP_BUTTON_PRESSED",
    "ESTOP_BUTTON_UNKNOWN",
    "ESTOP_BUTTON_RELEASED",
    "ESTOP_SOURCE_NONE",
    "ESTOP_SOURCE_USER",
    "ESTOP_SOURCE_UNKNOWN",
    "ESTOP_SOURCE_FAULT",
    "ESTOP_SOURCE_BRAIN",
    "ENABLE_TOPIC",
    "RESET_TOPIC",
    "STOP_TOPIC",
    "SOFTWARE_VERSION_PARAM",
    "ACCEPTED_SOFTWARE_VERSIONS",
    "ROBOT_DESCRIPTION_PARAM",
    "URDF_FRAGMENT_TOPIC",
    "BASE_FRAME",
    "hand_frame",
    "gripper_frame",
    "gripper_base_joint",
    "arm_mount_joint",
    "CAMERAS",
    "CAMERA_LIST_SERVICE",
    "CAMERA_OPEN_SERVICE",
    "CAMERA_CLOSE_SERVICE",
    "CAMERA_MODES",
    "CAMERA_CONTROL_EXPOSURE",
    "CAMERA_CONTROL_GAIN",
    "CAMERA_CONTROL_AUTO",
    "CAMERA_EXPOSURE_RANGE",
    "CAMERA_GAIN_RANGE",
    "CAMERA_POWER_SETTLE_S",
    "GRIPPER_PARAMETER_KEYS",
    "GRIPPER_MOUNT_OFFSET_M",
    "FINGER_BASE_HEIGHT_M",
    "FINGER_LENGTHS_M",
    "BARE_URDF_GRIPPER_OFFSET_M",
    "JOINT_THRESHOLD_RAD",
    "GRIPPER_DEAD_ZONE_PCT",
    "FINGER_TRAVEL_M",
    "COMMAND_TIMEOUT_S",
    "JOINT_STATES_RATE_HZ",
]

SIDES = ("left", "right")
#: SDK joint order of one arm, proximal to distal.
ARM_JOINT_SUFFIXES = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")

JOINT_STATES_TOPIC = "robot/joint_states"
ROBOT_STATE_TOPIC = "robot/state"
#: The robot's base frame (the URDF's root link): where targets and plans are expressed.
BASE_FRAME = "base"
#: The left hand camera's name for /cameras/open and its topics.
HAND_CAMERA = "left_hand_camera"

# baxter_core_msgs/JointCommand modes (same numbers as the message constants).
POSITION_MODE = 1
VELOCITY_MODE = 2
TORQUE_MODE = 3
RAW_POSITION_MODE = 4
# baxter_core_msgs/SolvePositionIK seed modes and result types.
SEED_AUTO = 0
SEED_USER = 1
SEED_CURRENT = 2
SEED_NS_MAP = 3
RESULT_INVALID = 0
# baxter_core_msgs/AssemblyState e-stop constants. UNKNOWN (2): the stop was asserted by a
# non-user source (a software stop); RELEASED (3): the button was pressed and is released, but
# the robot stays stopped until reset.
ESTOP_BUTTON_UNPRESSED = 0
ESTOP_BUTTON_PRESSED = 1
ESTOP_BUTTON_UNKNOWN = 2
ESTOP_BUTTON_RELEASED = 3
ESTOP_SOURCE_NONE = 0
ESTOP_SOURCE_USER = 1     # the red button
ESTOP_SOURCE_UNKNOWN = 2
ESTOP_SOURCE_FAULT = 3    # a joint fault
ESTOP_SOURCE_BRAIN = 4    # the brain's heartbeat lapsed

# Enable state (baxter_interface robot_enable.py): std_msgs/Bool, std_msgs/Empty, std_msgs/Empty.
ENABLE_TOPIC = "robot/set_super_enable"
RESET_TOPIC = "robot/set_super_reset"
STOP_TOPIC = "robot/set_super_stop"
#: The robot's software version string (e.g. "1.2.0.57"); baxter_interface 1.2.0 accepts 1.2.0.
SOFTWARE_VERSION_PARAM = "rethink/software_version"
#: Releases (major.minor prefixes) whose messages this package speaks: its baxter_core_msgs are
#: SDK 1.2.0's, and the MD5 sums must match the robot's.
ACCEPTED_SOFTWARE_VERSIONS = ("1.2",)
#: The robot's own URDF (with its calibrated arm mounts and whatever gripper fragment it has).
ROBOT_DESCRIPTION_PARAM = "robot_description"
#: baxter_core_msgs/URDFConfiguration: URDF fragments (e.g. a gripper) for the on-board model.
URDF_FRAGMENT_TOPIC = "robot/urdf"
#: Root frame of poses and tf lookups.
BASE_FRAME = "base"

# Cameras (baxter_interface camera.py, baxter_core_msgs CameraControl.msg). Only two of the three
# can be powered at once; closing one powers the other two, and a powered-off camera is not
# listed by cameras/list until about 5 s later (baxter_interface PR #43).
CAMERAS = ("head_camera", "left_hand_camera", "right_hand_camera")
CAMERA_LIST_SERVICE = "cameras/list"    # baxter_core_msgs/ListCameras
CAMERA_OPEN_SERVICE = "cameras/open"    # baxter_core_msgs/OpenCamera
CAMERA_CLOSE_SERVICE = "cameras/close"  # baxter_core_msgs/CloseCamera
#: (width, height) of the camera modes [px]; smaller modes are centred windows of 1280x800.
CAMERA_MODES = ((1280, 800), (960, 600), (640, 400), (480, 300), (384, 240), (320, 200))
CAMERA_CONTROL_EXPOSURE = 100
CAMERA_CONTROL_GAIN = 101
#: A control value of -1 (or a control not sent) is automatic.
CAMERA_CONTROL_AUTO = -1
#: Fixed exposure and gain ranges baxter_interface accepts (inclusive; the robot's own: unknown).
CAMERA_EXPOSURE_RANGE = (0, 100)
CAMERA_GAIN_RANGE = (0, 79)
#: Wait after closing a camera before the others are listed again [s] (baxter_interface PR #43).
CAMERA_POWER_SETTLE_S = 5.0

#: baxter_interface's move_to_joint_positions threshold (0.5 deg) [rad].
JOINT_THRESHOLD_RAD = 0.008726646
#: baxter_interface's default gripper dead band [% of the stroke].
GRIPPER_DEAD_ZONE_PCT = 5.0
#: Travel of one prismatic finger joint of the electric gripper (rethink_electric_gripper.xacro) [m].
FINGER_TRAVEL_M = 0.020833
#: Keys of the electric gripper's ``configure`` command (JSON args, each 0-100 %).
GRIPPER_PARAMETER_KEYS = ("velocity", "moving_force", "holding_force", "dead_zone")
# Electric gripper geometry along the hand's z (rethink_electric_gripper.xacro, fingers/*.xacro)
# [m]: hand -> gripper base, gripper base -> finger root, finger lengths of the finger variants.
# Fingertips = hand + mount + finger base + finger length (extended narrow: 0.1577 m).
GRIPPER_MOUNT_OFFSET_M = 0.025
FINGER_BASE_HEIGHT_M = 0.02
FINGER_LENGTHS_M = {"extended_narrow": 0.1127, "standard_narrow": 0.075}
#: <side>_gripper past <side>_hand in a robot's URDF without a gripper fragment (captured
#: /robot_description of real robots, 2014-15) [m].
BARE_URDF_GRIPPER_OFFSET_M = 0.025
#: The robot drops a position command older than this unless re-sent, then holds its current
#: angles [s] (the default joint_command_timeout; Arm_Control_Modes wiki).
COMMAND_TIMEOUT_S = 0.2
#: Rate of /robot/joint_states on the robot [Hz].
JOINT_STATES_RATE_HZ = 100.0


def check_side(side: str) -> str:
    """``side`` itself when it is 'left' or 'right'; ValueError otherwise."""
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return side


def other_side(side: str) -> str:
    """'right' for 'left' and 'left' for 'right'."""
    return "right" if check_side(side) == "left" else "left"


def arm_joint_names(side: str) -> List[str]:
    """The 7 arm joint names of ``side`` in SDK order (proximal to distal)."""
    return [f"{check_side(side)}_{s}" for s in ARM_JOINT_SUFFIXES]


def finger_joint_names(side: str) -> List[str]:
    """The two finger joint names of ``side``'s gripper as on /robot/joint_states."""
    p = check_side(side)[0]
    return [f"{p}_gripper_l_finger_joint", f"{p}_gripper_r_finger_joint"]


def hand_frame(side: str) -> str:
    """``<side>_hand``: the wrist's flange frame (z out of the hand)."""
    return f"{check_side(side)}_hand"


def gripper_frame(side: str) -> str:
    """``<side>_gripper``: the URDF's tool frame (endpoint_state and the IK service refer to it)."""
    return f"{check_side(side)}_gripper"


def gripper_base_joint(side: str) -> str:
    """``<side>_gripper_base``: the root joint of a gripper URDF fragment (parent ``<side>_hand``)."""
    return f"{check_side(side)}_gripper_base"


def arm_mount_joint(side: str) -> str:
    """``<side>_torso_arm_mount``: the fixed joint that places the arm on the torso (its origin is
    what a robot's own URDF calibrates per arm)."""
    return f"{check_side(side)}_torso_arm_mount"


def limb_namespace(side: str) -> str:
    """``robot/limb/<side>/`` (joint_command, endpoint_state, set_speed_ratio, ...)."""
    return f"robot/limb/{check_side(side)}/"


def gripper_namespace(side: str) -> str:
    """``robot/end_effector/<side>_gripper/`` (command, state, properties)."""
    return f"robot/end_effector/{check_side(side)}_gripper/"


def ik_service_name(side: str) -> str:
    """Rethink's IK service of ``side``: ``ExternalTools/<side>/PositionKinematicsNode/IKService``."""
    return f"ExternalTools/{check_side(side)}/PositionKinematicsNode/IKService"


def hand_camera_image_topic(camera: str = HAND_CAMERA) -> str:
    """``cameras/<camera>/image``."""
    return f"cameras/{camera}/image"


def hand_camera_info_topic(camera: str = HAND_CAMERA) -> str:
    """``cameras/<camera>/camera_info``."""
    return f"cameras/{camera}/camera_info"
