"""The Table 2 operator's hand over a trial (dualgrasp.sim.operator): in the frames while the robot
stands, out of them a reaction time after the camera first moves; ``never`` keeps it."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualgrasp.sim.operator import MOTION_ONSET_M, MOTION_ONSET_RAD, HandWithdrawal, OperatorHand


def _pose(x=0.0, yaw_rad=0.0):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw_rad).as_matrix()
    T[:3, 3] = [0.6 + x, 0.2, 0.4]
    return T


def test_hand_stays_while_the_robot_stands_and_leaves_a_reaction_time_after_it_moves():
    op = OperatorHand(HandWithdrawal.ON_MOTION, withdraw_after_s=1.0)
    # the selection's frames: the camera at rest (a settling arm moves well under the onset)
    assert all(op.visible(t, _pose(x=0.3 * MOTION_ONSET_M)) for t in np.arange(0.0, 5.0, 0.2))
    assert op.motion_onset is None
    # the approach starts at 5.0 s: the operator still shows the hand for the reaction time
    assert op.visible(5.0, _pose(x=2 * MOTION_ONSET_M))
    assert op.motion_onset == pytest.approx(5.0)
    assert op.visible(5.9, _pose(x=0.05))
    # then it is gone, also when the arm comes back to the rest pose (the near view, the return)
    assert not op.visible(6.0, _pose(x=0.1))
    assert not op.visible(30.0, _pose())


def test_a_turn_of_the_camera_is_a_motion_too():
    op = OperatorHand(withdraw_after_s=0.0)
    assert op.visible(0.0, _pose())
    assert op.visible(1.0, _pose(yaw_rad=0.5 * MOTION_ONSET_RAD))
    assert not op.visible(2.0, _pose(yaw_rad=2 * MOTION_ONSET_RAD))


def test_reset_is_a_new_trial_whose_first_capture_is_the_rest_pose():
    op = OperatorHand(withdraw_after_s=0.5)
    op.visible(0.0, _pose())
    op.visible(1.0, _pose(x=0.2))
    assert not op.visible(2.0, _pose(x=0.2))
    op.reset()
    # the camera now rests elsewhere (another trial's start): that is its rest pose
    assert op.visible(3.0, _pose(x=0.2)) and op.visible(10.0, _pose(x=0.2))


def test_never_keeps_the_hand_in_every_frame():
    op = OperatorHand(HandWithdrawal.NEVER)
    op.visible(0.0, _pose())
    assert op.visible(10.0, _pose(x=0.3)) and op.motion_onset is None


def test_a_negative_reaction_time_is_refused():
    with pytest.raises(ValueError, match="withdraw_after_s"):
        OperatorHand(withdraw_after_s=-1.0)
    with pytest.raises(ValueError):
        OperatorHand("sometimes")
