"""Stop signals: a Ctrl-C that lands inside a finalizer still stops the node at its next wait.

Python drops an exception raised in ``__del__``; rclpy's futures have one and are freed on every
service call, so without the deferral a Ctrl-C could be lost and the node would run on.
"""

from __future__ import annotations

import os
import signal

import pytest

from grasp_interface import process


@pytest.fixture
def stop_handler():
    """The nodes' SIGINT handler, installed for the test only, with nothing deferred."""
    previous = signal.signal(signal.SIGINT, process._interrupt)
    process._deferred_interrupt = False
    yield
    signal.signal(signal.SIGINT, previous)
    process._deferred_interrupt = False


class _SignalsItselfWhenFreed:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        sum(range(1000))  # Python runs the handler at a bytecode boundary: here, in __del__


def test_a_sigint_inside_a_finalizer_is_raised_at_the_next_wait(stop_handler):
    finalized = _SignalsItselfWhenFreed()
    del finalized  # raising here would be lost ("Exception ignored in ...")
    with pytest.raises(KeyboardInterrupt):
        process.raise_deferred_interrupt()
    process.raise_deferred_interrupt()  # raised once: nothing is left deferred


def test_a_sigint_elsewhere_raises_where_it_lands(stop_handler):
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        sum(range(1000))
    process.raise_deferred_interrupt()  # nothing was deferred


def test_the_lockstep_wait_raises_a_deferred_interrupt(rclpy_node, stop_handler):
    from std_msgs.msg import Empty

    from grasp_interface.lockstep import SubscriptionWaiter

    subscription = rclpy_node.create_subscription(
        Empty, "deferred_interrupt_probe", lambda message: None, 1
    )
    waiter = SubscriptionWaiter(rclpy_node.context, [subscription])
    assert waiter.wait(timeout_s=0.0) == ([], False)
    finalized = _SignalsItselfWhenFreed()
    del finalized
    with pytest.raises(KeyboardInterrupt):
        waiter.wait(timeout_s=0.0)
