"""dualgrasp: depth-adaptive dual-arm collaborative grasping for Baxter.

Pure-math modules (no rospy): camera, validation, markers, pose, depth, geometry, targets,
transforms, kinematics, scene, render, plan. ROS adapters live in scripts/ and in the modules
named ``*_ros`` or ``baxter``.
"""
__version__ = "0.1.0"
