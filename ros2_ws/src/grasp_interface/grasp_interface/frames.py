"""The frame every position on the grasp contract is expressed in.

Kept free of ROS imports so that the simulator's core and the spec can name it without rclpy;
:data:`grasp_interface.contract.BASE_FRAME` is this constant.
"""

from __future__ import annotations

BASE_FRAME = "panda_link0"
"""The frame of every position, orientation and goal on the contract: the robot base
(REP-103: x forward, y left, z up; metres), as a real Panda driver reports it."""

NO_FRAME = ""
"""The frame of a quantity that has none: velocities, angles, widths, forces."""
