"""Start-up shared by every grasp node process, and how its stop signals reach it."""

from __future__ import annotations

import signal
from types import FrameType

import rclpy
from rclpy.signals import SignalHandlerOptions

_deferred_interrupt = False


def _interrupt(signum: int, frame: FrameType | None) -> None:
    """Raise ``KeyboardInterrupt`` where the signal lands, unless that is inside a ``__del__``.

    Python runs a signal handler at whatever bytecode the main thread is at, finalizers
    included, and drops an exception raised in a ``__del__`` (it prints "Exception ignored
    in"). rclpy's futures and tasks have one and are freed on every service call, so a Ctrl-C
    landing there would leave a node running. It is kept for the next wait instead
    (:func:`raise_deferred_interrupt`).
    """
    global _deferred_interrupt
    caller = frame
    while caller is not None:
        if caller.f_code.co_name == "__del__":
            _deferred_interrupt = True
            return
        caller = caller.f_back
    raise KeyboardInterrupt


def raise_deferred_interrupt() -> None:
    """Raise the ``KeyboardInterrupt`` of a stop signal that arrived inside a finalizer.

    Called by the loops that wait on DDS, between waits.
    """
    global _deferred_interrupt
    if _deferred_interrupt:
        _deferred_interrupt = False
        raise KeyboardInterrupt


def init_ros(args: list[str] | None) -> None:
    """``rclpy.init`` with Ctrl-C and SIGTERM both raising ``KeyboardInterrupt``.

    rclpy's own handlers shut the context down under the node's feet, so it could no longer log
    how it stopped; and a shell ignores SIGINT for its background jobs, which a node must not
    inherit. With these handlers, Ctrl-C and ``docker stop`` both stop a node cleanly.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
