"""Start-up shared by every grasp node process."""

from __future__ import annotations

import signal

import rclpy
from rclpy.signals import SignalHandlerOptions


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def init_ros(args: list[str] | None) -> None:
    """``rclpy.init`` with Ctrl-C and SIGTERM both raising ``KeyboardInterrupt``.

    rclpy's own handlers shut the context down under the node's feet, so it could no longer log
    how it stopped; and a shell ignores SIGINT for its background jobs, which a node must not
    inherit. With these handlers, Ctrl-C and ``docker stop`` both stop a node cleanly.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
