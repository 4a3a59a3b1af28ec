"""Coupled pacing of two arms' trajectory streams while both grippers hold one object (pure: no rospy).

Why. The main controller streams the left arm and the auxiliary controller the right arm, each from
its own process, both indexed by the same clock from a common start stamp. When one streaming loop
is starved (a loaded workstation, a garbage collection, a page fault) its arm stands still while
the other goes on: at the holding speed (grasp.yaml ``plan.holding_cartesian_speed``, 75 mm/s) a
30 ms stall moves the grippers 2.3 mm against each other, beyond the hold watch's tolerance
(``controller.hold_distance_tolerance``, 2 mm), and a stalled loop that comes back jumps its arm
to where the clock says it should be. A real Baxter does the same: it holds the last command it got
(for its 0.2 s command timeout; then its current angles).

The rule. While holding, each stream commands the trajectory at its own *progress* ``p`` [s after
the phase's start stamp] instead of the clock time ``t``, and publishes ``p`` on every command;
each tick

    p <- min(p + min(dt, max_step), p_partner + lead, t)

where ``dt`` is the clock time since the previous tick and ``p_partner`` the partner's last
published progress (0 until its first message); ``p`` is published once its command went out. So:

- nothing is starved: ``p`` = ``t`` (a tick is 10 ms, the partner's report a tick old, ``lead``
  above that), the trajectory is streamed exactly as planned;
- a stream never commands more than ``lead`` seconds of trajectory ahead of its partner's progress:
  when the partner stalls or dies, this arm stops within ``lead`` (at the holding speed, 20 ms are
  1.5 mm), and the peer watch (controller.peer_timeout) ends the phase if the partner stays silent;
- a stream that comes back from a stall resumes from where it was (at most ``max_step`` further),
  it never jumps; the phase ends that much later (both arms alike); an arm never moves faster than
  its plan;
- ``p`` never runs ahead of the clock.

The divergence of the two arms' commanded progress is bounded by ``lead`` whatever the stalls; the
measured divergence adds each arm's tracking lag (the same for both arms on one trajectory
profile). On the simulated workcell's lockstep clock the streams are paired actors that cannot be
starved in simulated time (dualgrasp.sim.lockstep), and pacing is not used.
"""
from __future__ import annotations

import math
import threading
from typing import Callable, Optional

from dualgrasp.validation import check_positive

__all__ = ["CoupledPace"]


class CoupledPace:
    """One arm's progress along a holding phase's trajectory, paced by its partner's.

    Args:
        sequence: the phase's M1 sequence number (the partner's reports of other phases are ignored).
        lead: the most trajectory time [s] this arm may command ahead of the partner's last report.
        max_step: the most progress [s] one tick may add (a loop back from a stall does not jump).
        publish: callable(sequence, progress [s]) telling the partner this arm's progress.

    Thread safety: :meth:`partner` is called from a subscriber thread, :meth:`advance` from the
    streaming loop.
    """

    def __init__(self, sequence: int, lead: float, max_step: float, publish: Callable[[int, float], None]):
        self.sequence = int(sequence)
        self.lead = check_positive(lead, "lead")
        self.max_step = check_positive(max_step, "max_step")
        self._publish = publish
        self._lock = threading.Lock()
        self._partner = 0.0
        self._progress: Optional[float] = None
        self._last_clock: Optional[float] = None
        self.held_back = 0.0  # the most the clock ran ahead of this arm's progress [s] (a report figure)

    def partner(self, sequence: int, progress: float) -> None:
        """The partner's report: its progress [s] in phase ``sequence``."""
        if int(sequence) != self.sequence or not math.isfinite(progress):
            return
        with self._lock:
            self._partner = max(self._partner, float(progress))

    @property
    def partner_progress(self) -> float:
        with self._lock:
            return self._partner

    def advance(self, t: float) -> float:
        """The trajectory time [s] to command at clock time ``t`` [s after the start stamp] (>= 0).
        Call :meth:`report` once it was commanded."""
        t = max(0.0, float(t))
        if self._progress is None:
            p = min(t, self.partner_progress + self.lead)
        else:
            step = min(max(t - self._last_clock, 0.0), self.max_step)
            p = min(self._progress + step, self.partner_progress + self.lead, t)
        p = max(p, self._progress or 0.0)  # progress never goes back
        self._progress, self._last_clock = p, t
        self.held_back = max(self.held_back, t - p)
        return p

    def report(self) -> None:
        """Tell the partner the progress commanded last (after the command went out: the partner
        never paces itself by a point this arm has not been sent)."""
        if self._progress is not None:
            self._publish(self.sequence, self._progress)
