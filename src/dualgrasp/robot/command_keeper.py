"""Keep an arm's last position command alive between motions (pure: no rospy, time injected).

Why. Baxter drops a joint command ``joint_command_timeout`` after it arrived (0.2 s by default)
and then holds the arm's *current* angles (Arm_Control_Modes wiki; baxter-sdk-facts.md §2). A
loaded position-mode joint rests its steady-state error below its command, so holding the
measured angles sags the arm once more: 1.0 mm at the gripper at the start pose under the
``baxter`` error profile, 1.7 mm while both arms hold the bar, and the two arms by different
amounts. Without a keeper that happens after every phase, during each gripper motion (the close
takes about a second) and 0.2 s after every stop. The SDK's own joint trajectory action server
avoids it the same way: after a goal it re-sends the goal's last point at its control rate until
the next goal arrives (baxter_interface joint_trajectory_action.py, ``_command_stop``).

The rules (:class:`CommandKeeper`):

- every command the limb publishes is noted (:meth:`~CommandKeeper.sent`): a trajectory point,
  a single command, a stop's hold;
- the last one is due again once nothing was sent for half a ``period`` (:meth:`~CommandKeeper.due`,
  asked every ``period`` by a free-running timer: two commands are at most 1.5 periods apart,
  75 ms); while a stream runs (100 Hz) it never is;
- it is forgotten, never re-sent, once the last send is older than ``forget_after``: the robot
  has dropped it by then and holds its current angles, and sending the old command again would
  move the arm (after the process was stopped and resumed, say: the in-flight command);
- it is forgotten when the robot is not enabled (a disabled arm may have moved: re-enabled it
  must not jump back) and on :meth:`~CommandKeeper.forget` (the limb's abort of a stream: the
  stop decides what the arm holds, and commands nothing on doubtful joint states; an abort with a
  stop's hold kept leaves it kept).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from dualgrasp.robot.spec import COMMAND_TIMEOUT_S
from dualgrasp.validation import check_finite_array, check_positive

__all__ = ["KEEP_PERIOD_S", "FORGET_FRACTION", "KeptCommand", "CommandKeeper", "forget_after_for"]

#: How often the keeper looks at its command [s]: 20 Hz; a kept command then goes out at least
#: every 1.5 periods (75 ms), well within the robot's default 0.2 s command timeout (the robot
#: wants commands faster than 5 Hz).
KEEP_PERIOD_S = 0.05

#: A command older than this fraction of the robot's command timeout is not re-sent: it may have
#: timed out at the robot before the re-send arrives (transport and scheduling take the rest).
FORGET_FRACTION = 0.75


def forget_after_for(command_timeout: float) -> float:
    """The age [s] after which a command is forgotten, for the robot's command timeout [s]."""
    return FORGET_FRACTION * check_positive(command_timeout, "command_timeout")


@dataclass(frozen=True)
class KeptCommand:
    """A command to re-send: joint angles (7,) [rad, SDK order] and whether it is raw."""
    positions: np.ndarray
    raw: bool


class CommandKeeper:
    """The last command of one arm and when it went out (see the module docstring).

    Args:
        period: how often :meth:`due` is asked [s]; it re-sends once nothing was sent for half of it.
        forget_after: never re-send a command last sent longer ago than this [s]; must exceed
            ``period`` (default: for the robot's default command timeout, ``spec.COMMAND_TIMEOUT_S``).
    """

    def __init__(self, period: float = KEEP_PERIOD_S, forget_after: float = FORGET_FRACTION * COMMAND_TIMEOUT_S):
        self.period = check_positive(period, "period")
        self.forget_after = 0.0
        self.set_forget_after(forget_after)
        self._command: Optional[KeptCommand] = None
        self._sent_at = -np.inf

    def set_forget_after(self, seconds: float) -> None:
        """Change ``forget_after`` [s] (the robot's command timeout changed)."""
        seconds = check_positive(seconds, "forget_after")
        if seconds <= self.period:
            raise ValueError(f"forget_after ({seconds:.3f} s) must exceed the keep period ({self.period:.3f} s): "
                             "a kept command would time out at the robot between two re-sends")
        self.forget_after = seconds

    @property
    def command(self) -> Optional[KeptCommand]:
        """The command being kept, or None."""
        return self._command

    def sent(self, positions, raw: bool, now: float) -> None:
        """A command (7,) [rad] went out at ``now`` [s]: it is the one kept from now on."""
        q = check_finite_array(positions, "positions", shape=(7,)).copy()
        q.setflags(write=False)
        self._command = KeptCommand(q, bool(raw))
        self._sent_at = float(now)

    def forget(self) -> None:
        """Keep nothing (until the next :meth:`sent`)."""
        self._command = None

    def due(self, now: float, robot_active: bool = True) -> Optional[KeptCommand]:
        """The command to re-send at ``now`` [s], or None (nothing kept, sent recently, or
        forgotten now: too old, or ``robot_active`` False). The caller sends it and then calls
        :meth:`sent`."""
        if self._command is None:
            return None
        age = float(now) - self._sent_at
        if not robot_active or age > self.forget_after:
            self._command = None
            return None
        if age < 0.5 * self.period - 1e-9:
            return None
        return self._command

    def why_forgotten(self, now: float, robot_active: bool) -> str:
        """Why :meth:`due` would forget the kept command at ``now`` ('' when it would not)."""
        if self._command is None:
            return ""
        if not robot_active:
            return "the robot is not enabled"
        age = float(now) - self._sent_at
        if age > self.forget_after:
            return f"it was last sent {age:.2f} s ago (limit {self.forget_after:.2f} s)"
        return ""
