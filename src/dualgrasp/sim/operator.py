"""The operator's pointing hand in a Table 2 scene, over a trial (pure: no rospy).

The paper's operator points at the object to grasp (Eq. 11 chooses it after 3 consecutive
frames) and, as anyone standing at a moving robot does, takes the hand away once the robot moves.
The renderer pastes the hand's photo cut-out at a fixed position in the image (the far view's:
dualgrasp.sim.render), which is the hand's true place in the image only while the camera stands
where the scene put it. Were the cut-out kept while the left arm carries the camera down to its
pre-grasp pose, it would cover whatever lies at that pixel of the near view: a marker the
operator's real hand, 30 cm away in the world, would not hide.

:class:`OperatorHand` says, for each captured frame, whether the hand is in it:

- ``on_motion`` (the default): from the world's reset until the true camera has moved more than
  :data:`MOTION_ONSET_M` or :data:`MOTION_ONSET_RAD` from its pose at the first capture, and then
  for ``withdraw_after_s`` more (the operator's reaction and the hand's way out of the view);
- ``never``: the hand stays in every frame at its far-view pixel (the worst case for the
  near-range verification: it then refuses, arms stopped, as tested).
"""
from __future__ import annotations

import enum
from typing import Optional

import numpy as np
from scipy.spatial.transform import Rotation

from dualgrasp.validation import check_non_negative

__all__ = ["HandWithdrawal", "OperatorHand", "MOTION_ONSET_M", "MOTION_ONSET_RAD", "WITHDRAW_AFTER_S"]

#: The camera has moved (the robot started moving) once it is this far from its rest pose [m]:
#: well above the true pose's jitter at rest (none in the mock; a settling arm moves < 1 mm), well
#: below what an approach covers in its first 0.2 s.
MOTION_ONSET_M = 0.01

#: ... or turned by this much [rad] (1 deg).
MOTION_ONSET_RAD = np.deg2rad(1.0)

#: Time from the robot's first motion until the hand is out of the view [s]. Estimate: a human's
#: simple reaction time to a visual stimulus (about 0.2-0.3 s, textbook figure) plus the hand's
#: withdrawal of some 0.3 m at about 1 m/s; rounded up to 1 s.
WITHDRAW_AFTER_S = 1.0


class HandWithdrawal(enum.Enum):
    """When the operator takes the pointing hand away (scene key ``hand.withdraw``)."""

    ON_MOTION = "on_motion"
    NEVER = "never"


class OperatorHand:
    """Whether the operator's hand is in the frame captured at ``t`` [s] (see the module
    docstring). One instance per world; :meth:`reset` at every world reset (a new trial: the
    operator points again)."""

    def __init__(self, withdraw: HandWithdrawal = HandWithdrawal.ON_MOTION,
                 withdraw_after_s: float = WITHDRAW_AFTER_S):
        self.withdraw = HandWithdrawal(withdraw)
        self.withdraw_after_s = check_non_negative(withdraw_after_s, "withdraw_after_s")
        self._rest: Optional[np.ndarray] = None
        #: ROS time [s] at which the camera was first seen moving since the reset, or None
        self.motion_onset: Optional[float] = None

    def reset(self) -> None:
        """A new trial: the operator points again; the next capture's camera pose is the rest pose."""
        self._rest, self.motion_onset = None, None

    def visible(self, t: float, T_base_camera: np.ndarray) -> bool:
        """Whether the hand is in the frame captured at ``t`` [s] with the true optical frame at
        ``T_base_camera`` (4, 4, in base)."""
        if self.withdraw is HandWithdrawal.NEVER:
            return True
        T = np.asarray(T_base_camera, dtype=float)
        if self._rest is None:
            self._rest = T.copy()
        if self.motion_onset is None and self._moved(T):
            self.motion_onset = float(t)
        return self.motion_onset is None or float(t) < self.motion_onset + self.withdraw_after_s

    def _moved(self, T: np.ndarray) -> bool:
        shift = float(np.linalg.norm(T[:3, 3] - self._rest[:3, 3]))
        turn = float(Rotation.from_matrix(self._rest[:3, :3].T @ T[:3, :3]).magnitude())
        return shift > MOTION_ONSET_M or turn > MOTION_ONSET_RAD
