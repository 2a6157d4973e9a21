"""Asking a node's service a question over DDS, as a test does it."""

from __future__ import annotations

import time

from grasp_runtime.handshake import ASK_AGAIN_S


def ask(node, client, request, timeout: float = 10.0):
    """The server's answer to ``request``, which must change nothing on it (a query: parameters,
    the task spec): a request without an answer is sent again every ``ASK_AGAIN_S``.

    ``service_is_ready`` says only that this client has matched the server. Until the server has
    matched the client's response subscription too, its answer goes to no one (see
    :mod:`grasp_runtime.handshake`), and a single request can wait in vain.

    Raises:
        AssertionError: If no answer came within ``timeout`` seconds.
    """
    import rclpy

    assert client.wait_for_service(timeout_sec=30.0), f"no service '{client.srv_name}'"
    deadline = time.monotonic() + timeout
    while True:
        future = client.call_async(request)
        left = max(deadline - time.monotonic(), 0.01)
        rclpy.spin_until_future_complete(node, future, timeout_sec=min(ASK_AGAIN_S, left))
        if future.done() and future.result() is not None:
            return future.result()
        client.remove_pending_request(future)
        assert time.monotonic() < deadline, f"no answer from '{client.srv_name}'"
