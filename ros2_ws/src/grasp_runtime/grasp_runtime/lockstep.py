"""A lean wait on the lockstep hot path: commands (sim side) and observations (learner side).

An rclpy executor rebuilds its wait set from every entity of the node on each ``spin_once``
(parameter services, actions, timers...), which costs more than a whole physics step on a small
CPU. Lockstep stepping waits for one kind of message many thousand times per episode, so it waits
with a wait set of its own holding just those subscriptions (and, optionally, a few services
whose requests should interrupt the wait), and takes the messages directly. Everything else is
still served by the node's executor in between. This is the pattern of
``rclpy.wait_for_message``, kept alive across calls.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.service import Service
from rclpy.subscription import Subscription

from grasp_runtime.process import raise_pending_interrupt


class SubscriptionWaiter:
    """Waits until any of ``subscriptions`` has a message, or one of ``services`` a request.

    Args:
        context: The rclpy context of the subscriptions.
        subscriptions: Subscriptions whose messages are taken through this waiter.
        services: Services that merely interrupt a wait (the executor then serves them).
    """

    def __init__(
        self,
        context,
        subscriptions: Sequence[Subscription],
        services: Sequence[Service] = (),
    ) -> None:
        self._subscriptions = list(subscriptions)
        self._services = list(services)
        self._context = context
        self._wait_set = _rclpy.WaitSet(
            len(self._subscriptions), 0, 0, 0, len(self._services), 0, context.handle
        )

    def wait(self, timeout_s: float, poll_s: float = 0.0) -> tuple[list[int], bool]:
        """Block up to ``timeout_s``; return the indices of ready subscriptions and whether a
        service request is waiting.

        With ``poll_s`` > 0 it first polls without blocking for that long: when the answer is
        due within a millisecond or so, this saves waking a sleeping thread.

        Raises:
            KeyboardInterrupt: If a stop signal arrived that the node has not handled yet
                (see :func:`grasp_runtime.process.raise_pending_interrupt`).
        """
        raise_pending_interrupt()
        if poll_s > 0.0:
            deadline = time.perf_counter() + poll_s
            while time.perf_counter() < deadline:
                ready, service_ready = self._wait(0)
                if ready or service_ready:
                    return ready, service_ready
        return self._wait(int(timeout_s * 1e9))

    def _wait(self, timeout_ns: int) -> tuple[list[int], bool]:
        wait_set = self._wait_set
        wait_set.clear_entities()
        for subscription in self._subscriptions:
            wait_set.add_subscription(subscription.handle)
        for service in self._services:
            wait_set.add_service(service.handle)
        wait_set.wait(timeout_ns)
        ready = set(wait_set.get_ready_entities("subscription"))
        indices = [i for i, s in enumerate(self._subscriptions) if s.handle.pointer in ready]
        service_ready = bool(self._services and wait_set.get_ready_entities("service"))
        return indices, service_ready

    def take(self, index: int):
        """Take one message from subscription ``index``, or ``None`` if there is none.

        Raises:
            KeyboardInterrupt: If a stop signal arrived while the message was converted.
        """
        subscription = self._subscriptions[index]
        try:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        except RuntimeError:
            # The conversion to a Python message runs Python code inside pybind11: a stop
            # signal's KeyboardInterrupt raised there comes out as pybind11's "Unable to
            # convert call argument" RuntimeError. The stop is still pending: raise it.
            raise_pending_interrupt()
            raise
        return None if taken is None else taken[0]
