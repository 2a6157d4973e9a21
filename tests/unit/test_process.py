"""Stop signals: a Ctrl-C stops the node even where its exception is lost.

Python drops an exception raised in ``__del__`` (rclpy's futures have one and are freed on every
service call), and code that catches too much drops it silently; the stop stays pending, and
every wait raises it, until the node has handled it.
"""

from __future__ import annotations

import os
import signal

import pytest

from grasp_runtime import process


@pytest.fixture
def stop_handler():
    """The nodes' SIGINT handler, installed for the test only, with nothing pending."""
    previous = signal.signal(signal.SIGINT, process._interrupt)
    process.interrupt_handled()
    yield
    signal.signal(signal.SIGINT, previous)
    process.interrupt_handled()


class _SignalsItselfWhenFreed:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        sum(range(1000))  # Python runs the handler at a bytecode boundary: here, in __del__


def test_a_sigint_inside_a_finalizer_is_raised_at_the_next_wait(stop_handler):
    finalized = _SignalsItselfWhenFreed()
    del finalized  # raising here would be lost ("Exception ignored in ...")
    with pytest.raises(KeyboardInterrupt):
        process.raise_pending_interrupt()


def test_a_sigint_elsewhere_raises_where_it_lands(stop_handler):
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        sum(range(1000))


def test_a_swallowed_sigint_is_raised_at_every_wait_until_handled(stop_handler):
    try:
        os.kill(os.getpid(), signal.SIGINT)
        sum(range(1000))
    except BaseException:  # as a library that catches too much would
        pass
    for _ in range(2):
        with pytest.raises(KeyboardInterrupt):
            process.raise_pending_interrupt()
    process.interrupt_handled()
    process.raise_pending_interrupt()  # the node's shutdown may wait again


def test_the_lockstep_wait_raises_a_deferred_interrupt(rclpy_node, stop_handler):
    from std_msgs.msg import Empty

    from grasp_runtime.lockstep import SubscriptionWaiter

    subscription = rclpy_node.create_subscription(
        Empty, "deferred_interrupt_probe", lambda message: None, 1
    )
    waiter = SubscriptionWaiter(rclpy_node.context, [subscription])
    assert waiter.wait(timeout_s=0.0) == ([], False)
    finalized = _SignalsItselfWhenFreed()
    del finalized
    with pytest.raises(KeyboardInterrupt):
        waiter.wait(timeout_s=0.0)


class _HandleInterruptedInConversion:
    """What rclpy's take does when a stop signal lands while it converts the message: pybind11
    reports the KeyboardInterrupt raised in that Python code as a RuntimeError."""

    def take_message(self, msg_type, raw):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            sum(range(1000))
        except KeyboardInterrupt:
            raise RuntimeError("Unable to convert call argument '0' to Python object") from None


class _HandleThatFails:
    def take_message(self, msg_type, raw):
        raise RuntimeError("some other failure")


@pytest.mark.parametrize(
    ("handle", "raised"),
    [(_HandleInterruptedInConversion(), KeyboardInterrupt), (_HandleThatFails(), RuntimeError)],
)
def test_a_take_interrupted_in_conversion_raises_the_stop(rclpy_node, stop_handler, handle, raised):
    from types import SimpleNamespace

    from std_msgs.msg import Empty

    from grasp_runtime.lockstep import SubscriptionWaiter

    subscription = rclpy_node.create_subscription(
        Empty, "interrupted_take_probe", lambda message: None, 1
    )
    waiter = SubscriptionWaiter(rclpy_node.context, [subscription])
    waiter._subscriptions[0] = SimpleNamespace(handle=handle, msg_type=Empty, raw=False)
    with pytest.raises(raised):
        waiter.take(0)
