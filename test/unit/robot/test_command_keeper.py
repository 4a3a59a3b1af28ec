"""CommandKeeper: the last command is re-sent while nothing else is, never once the robot may
have dropped it, never after the robot stopped being enabled."""
import numpy as np
import pytest

from dualgrasp.robot.command_keeper import FORGET_FRACTION, KEEP_PERIOD_S, CommandKeeper, forget_after_for
from dualgrasp.robot.spec import COMMAND_TIMEOUT_S

Q = np.linspace(-0.5, 0.5, 7)


def test_the_last_command_is_due_once_nothing_was_sent_for_half_a_period():
    """Asked every period by a free-running timer, the gap between two commands stays under 1.5
    periods."""
    keeper = CommandKeeper()
    assert keeper.due(0.0) is None                         # nothing kept yet
    keeper.sent(Q, False, 1.0)
    assert keeper.due(1.0 + 0.4 * KEEP_PERIOD_S) is None   # sent recently
    kept = keeper.due(1.0 + 0.5 * KEEP_PERIOD_S)
    np.testing.assert_array_equal(kept.positions, Q)
    assert kept.raw is False


def test_a_stream_is_never_interrupted():
    keeper = CommandKeeper()
    for k in range(100):  # 100 Hz
        keeper.sent(Q + 0.001 * k, False, 0.01 * k)
        assert keeper.due(0.01 * k + 0.005) is None
    np.testing.assert_allclose(keeper.due(0.99 + KEEP_PERIOD_S).positions, Q + 0.099)  # its last point


def test_a_command_kept_for_long_stays_kept_while_it_is_re_sent():
    keeper = CommandKeeper()
    keeper.sent(Q, True, 0.0)
    t = 0.0
    for _ in range(200):  # 10 s of 20 Hz re-sends
        t += KEEP_PERIOD_S
        kept = keeper.due(t)
        assert kept is not None and kept.raw
        keeper.sent(kept.positions, kept.raw, t)


def test_a_command_older_than_the_forget_age_is_never_sent_again():
    """The process stopped past the robot's timeout: the robot holds its current angles, and the old
    command would move the arm back."""
    keeper = CommandKeeper()
    keeper.sent(Q, False, 0.0)
    late = FORGET_FRACTION * COMMAND_TIMEOUT_S + 0.01
    assert "last sent" in keeper.why_forgotten(late, True)
    assert keeper.due(late) is None
    assert keeper.command is None
    assert keeper.due(late + 10.0) is None


def test_a_disabled_robot_forgets_the_command_for_good():
    keeper = CommandKeeper()
    keeper.sent(Q, False, 0.0)
    assert keeper.why_forgotten(KEEP_PERIOD_S, robot_active=False) == "the robot is not enabled"
    assert keeper.due(KEEP_PERIOD_S, robot_active=False) is None
    assert keeper.due(2 * KEEP_PERIOD_S, robot_active=True) is None  # re-enabled: nothing jumps back


def test_forget_and_the_next_command():
    keeper = CommandKeeper()
    keeper.sent(Q, False, 0.0)
    keeper.forget()
    assert keeper.due(KEEP_PERIOD_S) is None
    keeper.sent(-Q, False, 1.0)
    np.testing.assert_array_equal(keeper.due(1.0 + KEEP_PERIOD_S).positions, -Q)


def test_the_forget_age_follows_the_robot_timeout_and_must_exceed_the_period():
    assert forget_after_for(0.2) == pytest.approx(0.15)
    keeper = CommandKeeper()
    keeper.set_forget_after(forget_after_for(1.0))
    keeper.sent(Q, False, 0.0)
    assert keeper.due(0.5) is not None
    with pytest.raises(ValueError, match="keep period"):
        keeper.set_forget_after(0.5 * KEEP_PERIOD_S)
    with pytest.raises(ValueError):
        keeper.sent(np.full(7, np.nan), False, 0.0)


def test_the_kept_command_cannot_be_changed_from_outside():
    keeper = CommandKeeper()
    q = Q.copy()
    keeper.sent(q, False, 0.0)
    q[0] = 9.0
    assert keeper.command.positions[0] == Q[0]
    with pytest.raises(ValueError):
        keeper.command.positions[0] = 1.0
