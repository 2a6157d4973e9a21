"""Start-up shared by every grasp node process, and how its stop signals reach it."""

from __future__ import annotations

import signal
from types import FrameType

import rclpy
from rclpy.signals import SignalHandlerOptions

_pending_interrupt = False


def _interrupt(signum: int, frame: FrameType | None) -> None:
    """Raise ``KeyboardInterrupt`` where the signal lands, unless that is inside a ``__del__``;
    either way the stop stays pending until the node's handler has taken it.

    Python runs a signal handler at whatever bytecode the main thread is at, finalizers
    included, and drops an exception raised in a ``__del__`` (it prints "Exception ignored
    in"). rclpy's futures and tasks have one and are freed on every service call, so a Ctrl-C
    landing there is not raised at all but left for the next wait. Code that catches more than
    it should (a library's ``except BaseException`` around an optional import, a ``finally``
    that returns) can swallow the exception too, and silently: so until the node reports the
    stop (:func:`interrupt_handled`), every wait raises it again
    (:func:`raise_pending_interrupt`).
    """
    global _pending_interrupt
    _pending_interrupt = True
    caller = frame
    while caller is not None:
        if caller.f_code.co_name == "__del__":
            return
        caller = caller.f_back
    raise KeyboardInterrupt


def raise_pending_interrupt() -> None:
    """Raise ``KeyboardInterrupt`` if a stop signal arrived that the node has not handled yet.

    Called by the loops that wait on DDS, between waits.
    """
    if _pending_interrupt:
        raise KeyboardInterrupt


def interrupt_handled() -> None:
    """Called where a node takes its ``KeyboardInterrupt``: its shutdown may wait on DDS."""
    global _pending_interrupt
    _pending_interrupt = False


def init_ros(args: list[str] | None) -> None:
    """``rclpy.init`` with Ctrl-C and SIGTERM both raising ``KeyboardInterrupt``.

    rclpy's own handlers shut the context down under the node's feet, so it could no longer log
    how it stopped; and a shell ignores SIGINT for its background jobs, which a node must not
    inherit. With these handlers, Ctrl-C and ``docker stop`` both stop a node cleanly.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
