"""One wait helper for everything that blocks on the robot (pure: rospy only if it is running).

:func:`wait_for` polls a condition at a rate until it holds, the timeout passes (raises
:class:`~dualgrasp.errors.WaitTimeout`) or ROS shuts down (raises
:class:`~dualgrasp.errors.Shutdown`). The timeout is measured on the monotonic wall clock, so a
paused simulated clock cannot make a wait hang.
"""
from __future__ import annotations

import sys
import time
from typing import Callable, Optional, Union

from dualgrasp.errors import Shutdown, WaitTimeout
from dualgrasp.validation import check_positive

__all__ = ["wait_for", "ros_is_shutdown"]


def ros_is_shutdown() -> bool:
    """True when rospy has been imported, initialised and is shutting down."""
    rospy = sys.modules.get("rospy")
    if rospy is None:
        return False
    return bool(rospy.core.is_initialized() and rospy.is_shutdown())


def wait_for(
    condition: Callable[[], object],
    timeout: float,
    rate: float = 100.0,
    description: Union[str, Callable[[], str]] = "a condition",
    on_wait: Optional[Callable[[], None]] = None,
    is_shutdown: Callable[[], bool] = ros_is_shutdown,
):
    """Wait until ``condition()`` returns a truthy value and return that value.

    Args:
        condition: called once per cycle; its first truthy result is returned.
        timeout: seconds (wall clock) before giving up; must be > 0.
        rate: polling rate in Hz (> 0).
        description: what is awaited, for the error message ("first message on /robot/state");
            a callable is evaluated only when the wait fails, so it can report live values
            (e.g. the remaining joint error).
        on_wait: called after each unsuccessful check (e.g. to republish a command).
        is_shutdown: shutdown check (default: rospy's, when rospy is running).

    Raises:
        WaitTimeout: the condition did not hold within ``timeout``.
        Shutdown: ``is_shutdown()`` became true first.
        ValueError: timeout or rate not positive.
    """
    timeout = check_positive(timeout, "timeout")
    period = 1.0 / check_positive(rate, "rate")
    deadline = time.monotonic() + timeout
    while True:
        result = condition()
        if result:
            return result
        if is_shutdown():
            raise Shutdown(f"shutdown while waiting for {_describe(description)}")
        now = time.monotonic()
        if now >= deadline:
            raise WaitTimeout(f"timed out after {timeout:.3g} s waiting for {_describe(description)}")
        if on_wait is not None:
            on_wait()
        time.sleep(min(period, max(0.0, deadline - now)))


def _describe(description) -> str:
    return description() if callable(description) else str(description)
