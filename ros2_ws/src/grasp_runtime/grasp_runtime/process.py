"""Start-up shared by every grasp node process, how its stop signals reach it, and how it ends.

Every executable (``sim_node``, ``train``, ``evaluate``, ``demonstrate``, ``record``, ``bag
play``) ends by one rule, :func:`exit_status`: a failure of what it depends on (an environment
that stops answering, a bag that cannot be written) is status 1 with one message; bad
parameters or files are status 2 with one line on stderr, no traceback; an interrupt is 130
where it cuts a run short, 0 where it is the normal way to stop (a recorder, a player); and
anything else is a bug, raised with its traceback.
"""

from __future__ import annotations

import signal
import sys
from types import FrameType

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

FAILED = 1
"""Exit status of a process stopped by a failure of what it depends on (an environment, a bag)."""
BAD_INPUT = 2
"""Exit status of a process refused for its parameters or files."""
INTERRUPTED = 130
"""Exit status of an interrupted run (128 + SIGINT, as a shell reports it)."""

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


def _interrupt_in_c(error: BaseException) -> bool:
    """Whether ``error`` is a Ctrl-C that landed in Python code called back from C or C++.

    rclpy's take_response builds the response message by calling Python; a ``KeyboardInterrupt``
    raised there comes back as a ``SystemError`` ("returned a result with an exception set")
    whose cause is the interrupt.
    """
    return isinstance(error, SystemError) and isinstance(error.__cause__, KeyboardInterrupt)


def exit_status(
    program: str,
    error: BaseException,
    *,
    bad_input: tuple[type[BaseException], ...] = (),
    failures: tuple[type[BaseException], ...] = (),
    logged_failures: tuple[type[BaseException], ...] = (),
    node: Node | None = None,
    interrupted: int = INTERRUPTED,
) -> int:
    """Reports an error a process stops on and returns its exit status.

    Args:
        program: The executable's name, which starts its stderr lines.
        error: What stopped it.
        bad_input: Errors that mean bad parameters or files (:data:`BAD_INPUT`).
        failures: Errors of what it depends on (:data:`FAILED`), reported on stderr.
        logged_failures: The same, reported in ``node``'s log where there is a node (an
            environment that failed: the log says when, beside the node's other lines).
        node: The process's node, if it was created.
        interrupted: The status of an interrupt: :data:`INTERRUPTED` for a run it cuts short,
            0 for a process whose normal end it is.

    Returns:
        The status to exit with.

    Raises:
        BaseException: ``error`` itself, if it is of none of these kinds (a bug: its traceback
            is worth seeing).
    """
    if isinstance(error, logged_failures):
        if node is not None:
            node.get_logger().error(f"{error}; stopping")
        else:
            print(f"{program}: {error}", file=sys.stderr)
        return FAILED
    if isinstance(error, failures):
        print(f"{program}: {error}", file=sys.stderr)
        return FAILED
    if isinstance(error, bad_input):
        print(f"{program}: {error}", file=sys.stderr)  # one line, no traceback
        return BAD_INPUT
    if isinstance(error, (KeyboardInterrupt, ExternalShutdownException)) or _interrupt_in_c(error):
        interrupt_handled()
        if node is not None and interrupted:
            node.get_logger().info("interrupted; stopping")
        return interrupted
    raise error
