"""Why a Ctrl-C can be lost in an rclpy process, shown: SIGINTs delivered at random moments,
counted as raised or lost, with a handler that raises wherever the signal lands ("naive") and
with grasp_runtime's (which defers a signal that lands in a finalizer to the next wait).

Python runs a signal handler at whatever bytecode the main thread is at. When that is inside a
``__del__``, an exception the handler raises is printed as "Exception ignored in: <function
Future.__del__ ...>" and dropped: rclpy frees a ``Future`` (and a ``Task``) on every service
call, so a node that calls services loses a Ctrl-C now and then. ``--loop services`` calls a
service in a loop, as a learner's resets do; ``--loop futures`` creates and frees rclpy futures
in a loop, which lands the signal in their ``__del__`` often.

Usage (in ``./grasp shell``; a ROS domain of its own)::

    python scripts/lost_sigint.py --handler naive --loop futures --trials 2000
    python scripts/lost_sigint.py --handler grasp_runtime --loop futures --trials 2000
"""

from __future__ import annotations

import argparse
import random
import signal
import sys
import threading
import time

import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from grasp_runtime.process import _interrupt, interrupt_handled, raise_pending_interrupt

WINDOW_S = 0.004
"""The signal comes at a random moment within this many seconds of a trial's start."""
PATIENCE_S = 0.1
"""A signal not raised this long after it was sent is lost."""


def _naive(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--handler", choices=("naive", "grasp_runtime"), default="naive")
    parser.add_argument("--loop", choices=("services", "futures"), default="futures")
    parser.add_argument("--trials", type=int, default=1000)
    options = parser.parse_args(argv)
    ours = options.handler == "grasp_runtime"
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt if ours else _naive)
    server = rclpy.create_node("lost_sigint_server")
    caller = rclpy.create_node("lost_sigint_caller")
    client = caller.create_client(GetParameters, "/lost_sigint_server/get_parameters")
    executor = SingleThreadedExecutor()
    executor.add_node(server)
    executor.add_node(caller)
    while not client.service_is_ready():
        executor.spin_once(timeout_sec=0.05)

    def work() -> None:
        if options.loop == "services":
            future = client.call_async(GetParameters.Request(names=["use_sim_time"]))
            executor.spin_until_future_complete(future, timeout_sec=0.05)
        else:
            for _ in range(100):
                Future()  # freed at once: its __del__ runs here
        if ours:
            raise_pending_interrupt()  # what every wait of a grasp node does

    main_thread = threading.get_ident()
    lost = 0
    for _ in range(options.trials):
        timer = threading.Timer(
            random.uniform(0.0, WINDOW_S), signal.pthread_kill, (main_thread, signal.SIGINT)
        )
        raised = False
        try:
            timer.start()
            deadline = time.monotonic() + WINDOW_S + PATIENCE_S
            while time.monotonic() < deadline:
                work()
        except KeyboardInterrupt:
            raised = True
        except SystemError as error:  # raised in Python code that C++ called back: ours
            if not isinstance(error.__cause__, KeyboardInterrupt):
                raise
            raised = True
        timer.join()
        interrupt_handled()
        lost += not raised
    print(
        f"{options.handler} handler, {options.loop} loop: {lost} of {options.trials} SIGINTs lost",
        flush=True,
    )
    executor.shutdown()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
