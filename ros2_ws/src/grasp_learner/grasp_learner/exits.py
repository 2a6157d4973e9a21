"""How the learner's executables end when they cannot go on: the rule of
:func:`grasp_runtime.process.exit_status`, with the environments' errors as its logged failures.

``train``, ``evaluate`` and ``demonstrate`` share it: an environment that fails (no answer, a
broken protocol) ends the run with status 1 and says so in the node's log; bad parameters or
files end it with status 2 and one line on stderr, no traceback; an interrupt ends it with 130.
"""

from __future__ import annotations

from rclpy.node import Node

from grasp_learner.ros_env import EnvProtocolError, EnvUnavailableError
from grasp_runtime import process
from grasp_runtime.process import BAD_INPUT, INTERRUPTED
from grasp_runtime.process import FAILED as ENV_FAILED

__all__ = ["BAD_INPUT", "ENV_FAILED", "INTERRUPTED", "exit_status"]


def exit_status(
    program: str,
    node: Node | None,
    error: BaseException,
    bad_input: tuple[type[BaseException], ...],
    failures: tuple[type[BaseException], ...] = (),
) -> int:
    """:func:`grasp_runtime.process.exit_status` for a learner's executable: its
    environments' errors (:class:`EnvUnavailableError`, :class:`EnvProtocolError`) go to the
    node's log with status 1.

    Raises:
        BaseException: ``error`` itself, if it is of none of these kinds.
    """
    return process.exit_status(
        program,
        error,
        bad_input=bad_input,
        failures=failures,
        logged_failures=(EnvUnavailableError, EnvProtocolError),
        node=node,
    )
