"""Whether an environment has matched a node's subscriptions: ask it for its task spec.

A subscription that counts a publisher says only that this side has matched it. The publisher's
side learns of the subscription from its own discovery, and until then sends to no one: the
first messages of an episode would be lost to a recorder or a camera strip that starts then.
ROS 2 has no call that asks the other side. But a process announces its subscriptions in one
reliable, ordered discovery stream (an RTPS built-in endpoint; its publications go in another),
and a service answers on the client's response subscription. So a client created after the
subscriptions, once answered, proves the environment had matched them all.

The publications' stream is ordered too, which gives the other direction: a server that receives
a request from a client created after the caller's publishers has discovered those publishers,
so it can say whether it has matched them all. A recorder answers a learner so (its
``get_state``), before the learner's first episode.

:class:`SpecHandshake` is that question, polled from the caller's own loop and executor; it is
a :class:`Query`, which asks any service until it answers (a learner asks its recorders so, see
``grasp_learner.events.wait_for_recorders``).
"""

from __future__ import annotations

from typing import Any

from rclpy.client import Client
from rclpy.node import Node
from rclpy.task import Future

from grasp_interface import contract
from grasp_msgs.srv import GetTaskSpec

ASK_AGAIN_S = 1.0
"""Seconds before an unanswered request is sent again: a request or a response can be lost while
the two sides of the service have not matched each other yet."""


class Query:
    """Asks the service ``name`` of type ``srv_type`` until it answers.

    :meth:`poll` sends the request (again, every ``ask_again_s`` without an answer) and returns
    the answer once one came; the caller spins ``node`` in between. :meth:`ask_again` forgets
    the answer, so that the next poll asks anew (a "not yet" answer). :meth:`close` destroys the
    client.
    """

    def __init__(
        self, node: Node, srv_type: type, name: str, ask_again_s: float = ASK_AGAIN_S
    ) -> None:
        self._node = node
        self._srv_type = srv_type
        self._ask_again_s = ask_again_s
        self.client: Client = node.create_client(srv_type, name)
        self._future: Future | None = None
        self._sent = 0.0

    def poll(self, now: float) -> Any | None:
        """The answer, or None while none came; sends a request where one is due.

        Args:
            now: ``time.monotonic()``, the clock of the resends.
        """
        future = self._future
        if future is not None and future.done() and future.result() is not None:
            return future.result()
        due = future is None or now - self._sent > self._ask_again_s
        if due and self.client.service_is_ready():
            if future is not None:
                self.client.remove_pending_request(future)
            self._future, self._sent = self.client.call_async(self._srv_type.Request()), now
        return None

    def ask_again(self) -> None:
        """Forget the answer: the next :meth:`poll` sends a new request."""
        self._future = None

    def close(self) -> None:
        self._node.destroy_client(self.client)


class SpecHandshake(Query):
    """Asks the environment in ``namespace`` for its task spec until it answers.

    Create it after the subscriptions it vouches for, and poll :meth:`answered`.
    """

    def __init__(self, node: Node, namespace: str, ask_again_s: float = ASK_AGAIN_S) -> None:
        name = contract.join_namespace(namespace, contract.TASK_SPEC.name)
        super().__init__(node, GetTaskSpec, name, ask_again_s)

    def answered(self, now: float) -> bool:
        """Whether the environment has answered; sends a request where one is due."""
        return self.poll(now) is not None
