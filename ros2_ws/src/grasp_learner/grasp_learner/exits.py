"""How the learner's executables end when they cannot go on: one status and one message each.

``train``, ``evaluate`` and ``demonstrate`` share the rule: an environment that fails (no answer,
a broken protocol) ends the run with status 1 and says so in the node's log; bad parameters or
files end it with status 2 and one line on stderr, no traceback; an interrupt ends it with 130.
"""

from __future__ import annotations

import sys

from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from grasp_interface.process import interrupt_handled
from grasp_learner.ros_env import EnvProtocolError, EnvUnavailableError

ENV_FAILED = 1
"""Exit status of a run stopped by an environment that failed."""
BAD_INPUT = 2
"""Exit status of a run refused for its parameters or files."""
INTERRUPTED = 130
"""Exit status of an interrupted run (128 + SIGINT, as a shell reports it)."""


def _interrupt_in_c(error: BaseException) -> bool:
    """Whether ``error`` is a Ctrl-C that landed in Python code called back from C or C++.

    rclpy's take_response builds the response message by calling Python; a ``KeyboardInterrupt``
    raised there comes back as a ``SystemError`` ("returned a result with an exception set")
    whose cause is the interrupt.
    """
    return isinstance(error, SystemError) and isinstance(error.__cause__, KeyboardInterrupt)


def exit_status(
    program: str,
    node: Node | None,
    error: BaseException,
    bad_input: tuple[type[BaseException], ...],
    failures: tuple[type[BaseException], ...] = (),
) -> int:
    """Reports an error an executable stops on and returns its exit status.

    Args:
        program: The executable's name, which starts its stderr lines.
        node: The executable's node, if it was created (its log gets the environment errors).
        error: What stopped it.
        bad_input: Errors that mean bad parameters or files (status 2).
        failures: Further errors that stop the run as a failed environment does (status 1),
            reported on stderr.

    Returns:
        The status to exit with.

    Raises:
        BaseException: ``error`` itself, if it is of none of these kinds (a bug: its traceback
            is worth seeing).
    """
    if isinstance(error, (EnvUnavailableError, EnvProtocolError)):
        if node is not None:
            node.get_logger().error(f"{error}; stopping")
        else:
            print(f"{program}: {error}", file=sys.stderr)
        return ENV_FAILED
    if isinstance(error, failures):
        print(f"{program}: {error}", file=sys.stderr)
        return ENV_FAILED
    if isinstance(error, bad_input):
        print(f"{program}: {error}", file=sys.stderr)  # one line, no traceback
        return BAD_INPUT
    if isinstance(error, (KeyboardInterrupt, ExternalShutdownException)) or _interrupt_in_c(error):
        interrupt_handled()
        if node is not None:
            node.get_logger().info("interrupted; stopping")
        return INTERRUPTED
    raise error
