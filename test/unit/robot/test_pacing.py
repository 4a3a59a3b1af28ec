"""dualgrasp.robot.pacing: two arms' streams paced by each other while both hold one object.

Ground truth: two simulated streaming loops at 100 Hz on one clock, each commanding a 1 s ramp
trajectory at its CoupledPace's progress, the reports crossing with one tick of delay; one loop is
starved (skips its ticks) for a while. The commanded progress of the two arms must never differ by
more than ``lead`` (plus the one-tick report age), a starved loop must resume without a jump, and
an unstarved pair must follow the clock exactly.
"""
import math

import numpy as np
import pytest

from dualgrasp.robot.pacing import CoupledPace

PERIOD = 0.01  # the streams' command period [s]
LEAD = 0.02
MAX_STEP = 0.02
END = 1.0  # trajectory length [s]


class Pair:
    """Two paces wired to each other; a report reaches the partner at the next tick (transport)."""

    def __init__(self, lead=LEAD, max_step=MAX_STEP):
        self.outbox = {"left": [], "right": []}
        self.paces = {side: CoupledPace(7, lead, max_step, self._sender(side)) for side in ("left", "right")}

    def _sender(self, side):
        return lambda seq, p: self.outbox[side].append((seq, p))

    def deliver(self):
        for side, other in (("left", "right"), ("right", "left")):
            for seq, p in self.outbox[side]:
                self.paces[other].partner(seq, p)
            self.outbox[side].clear()


def run(starved=None, ticks=400, lead=LEAD, max_step=MAX_STEP):
    """Simulate ``ticks`` ticks; ``starved``: {side: (t0, t1)} the loop skips its ticks in [t0, t1).
    Returns {side: [(t, p), ...]} of the commands sent."""
    pair = Pair(lead, max_step)
    starved = starved or {}
    sent = {"left": [], "right": []}
    for k in range(ticks):
        t = k * PERIOD
        for side in ("left", "right"):
            t0, t1 = starved.get(side, (math.inf, math.inf))
            if t0 <= t < t1:
                continue
            if sent[side] and sent[side][-1][1] >= END:
                continue  # this stream ended
            sent[side].append((t, pair.paces[side].advance(t)))
            pair.paces[side].report()
        pair.deliver()
    return sent, pair


def progress_at(commands, t):
    """The progress last commanded at or before ``t`` (0 before the first command)."""
    ps = [p for (tc, p) in commands if tc <= t + 1e-9]
    return ps[-1] if ps else 0.0


def max_divergence(sent, ticks=400):
    return max(abs(progress_at(sent["left"], k * PERIOD) - progress_at(sent["right"], k * PERIOD))
               for k in range(ticks))


def test_without_stalls_both_arms_follow_the_clock_exactly():
    sent, pair = run()
    for side in ("left", "right"):
        ts, ps = np.array(sent[side]).T
        np.testing.assert_allclose(ps[ts <= END], ts[ts <= END], atol=1e-12)
        assert pair.paces[side].held_back == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("stall", [0.03, 0.1, 0.5])
def test_a_starved_loop_holds_the_partner_within_lead(side, stall):
    sent, pair = run({side: (0.3, 0.3 + stall)})
    # the commanded progress of the two arms differs by at most lead (+ the one-tick report age)
    assert max_divergence(sent) <= LEAD + PERIOD + 1e-9
    # the partner really was held back (unpaced it would have run ahead by the whole stall)
    partner = "right" if side == "left" else "left"
    assert pair.paces[partner].held_back >= stall - LEAD - 2 * PERIOD - 1e-9


@pytest.mark.parametrize("stall", [0.1, 0.5])
def test_a_loop_back_from_a_stall_resumes_without_a_jump(stall):
    sent, pair = run({"right": (0.3, 0.3 + stall)})
    ps = np.array([p for _, p in sent["right"]])
    steps = np.diff(ps)
    assert steps.max() <= MAX_STEP + 1e-12  # never more trajectory time per command than max_step
    assert np.all(steps >= 0)  # never backwards
    # both reach the end, later than planned by about the stall (nothing skipped)
    t_end = {s: next(t for t, p in sent[s] if p >= END) for s in ("left", "right")}
    for s in ("left", "right"):
        assert END + stall - 2 * MAX_STEP <= t_end[s] <= END + stall + 3 * PERIOD
    assert pair.paces["left"].held_back >= stall - LEAD - 2 * PERIOD


def test_a_dead_partner_stops_this_arm_within_lead():
    sent, _ = run({"right": (0.4, math.inf)}, ticks=200)
    left = np.array([p for _, p in sent["left"]])
    right_last = progress_at(sent["right"], 10.0)
    assert left.max() <= right_last + LEAD + 1e-9
    assert left.max() < 0.45  # stopped, not run to the end


def test_progress_never_runs_ahead_of_the_clock():
    pace = CoupledPace(1, LEAD, MAX_STEP, lambda *_: None)
    pace.partner(1, 5.0)  # a partner far ahead (reports of a clock that runs fast)
    assert pace.advance(0.1) == pytest.approx(0.1)
    assert pace.advance(0.11) == pytest.approx(0.11)


def test_reports_of_other_phases_and_nan_are_ignored():
    pace = CoupledPace(3, LEAD, MAX_STEP, lambda *_: None)
    pace.partner(2, 0.5)
    pace.partner(3, float("nan"))
    assert pace.partner_progress == 0.0
    assert pace.advance(0.5) == pytest.approx(LEAD)  # the partner has not started: at most lead


def test_each_command_is_published_with_the_sequence():
    published = []
    pace = CoupledPace(9, LEAD, MAX_STEP, lambda seq, p: published.append((seq, p)))
    pace.partner(9, 1.0)
    pace.report()  # nothing commanded yet: nothing to tell
    for t in (0.0, 0.01, 0.02):
        pace.advance(t)
        pace.report()
    assert published == [(9, 0.0), (9, pytest.approx(0.01)), (9, pytest.approx(0.02))]


@pytest.mark.parametrize("bad", [0.0, -0.01, float("nan")])
def test_bad_settings_are_refused(bad):
    with pytest.raises(ValueError):
        CoupledPace(1, bad, MAX_STEP, lambda *_: None)
    with pytest.raises(ValueError):
        CoupledPace(1, LEAD, bad, lambda *_: None)
