"""Cost of a 128x128 RGB-D frame every control step, idea by idea, against the camera off.

Each idea renders one frame after every control step of a :class:`grasp_sim.env.GoalEnvCore`
(random actions, episodes of 50 steps, reset time included). Every idea runs episode pairs, one
episode with frames and one without, with the same actions and seed, in alternating order so
that drifting machine load hits both alike. The table gives, per idea, the medians over its
pairs of the extra time per frame and of the ratio (step + camera) / step, and the camera-off
step time. The ideas:

* naive: ``getCameraImage`` on the physics server itself (TinyRenderer), as it comes or with
  flags (no segmentation mask, no shadow, no lighting), or with the hardware OpenGL renderer of
  the EGL plugin when it loads (without a GPU, Mesa's llvmpipe); the EGL idea steps an
  environment of its own and runs last, since the plugin stays loaded.
* copy: :class:`grasp_sim.camera.Camera` drawing its render-only copy of the whole scene every
  frame (``cache_background=False``) with the visual meshes, the collision shapes or one box per
  collision mesh.
* cached: the same with the still background cached and the moving links drawn into their image
  window only (``cache_background=True``, the default).
* appearance: the default camera with a new appearance every episode (:mod:`grasp_sim.appearance`):
  varied light and colours, then shadows as well (the renderer's shadow map,
  :mod:`grasp_sim.shadows`).
* thread: the default camera's link poses read after step k and the frame drawn by a second
  thread during step k + 1.
* process: the same with the frame drawn by the camera's worker process
  (``worker_process=True``), scheduled freely or alone on the last CPU (the stepping process
  then kept off it).

The physics server is the environment's private ``_sim`` attribute, and the thread idea uses the
camera's private renderer: both are only read here.

Usage::

    PYTHONPATH=ros2_ws/src/grasp_sim python benchmarks/bench_camera.py [--task pick_and_place]
        [--pairs 10] [--slow-pairs 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import queue
import statistics
import threading
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pybullet

from grasp_sim.appearance import AppearanceRanges
from grasp_sim.camera import Camera
from grasp_sim.camera_model import CameraConfig
from grasp_sim.env import GoalEnvCore
from grasp_sim.renderer import rgb_from_packed

EPISODE_STEPS = 50
CONFIG = CameraConfig(width=128, height=128)

Hook = Callable[[], None]


class Idea:
    """One way of producing a frame per control step.

    Args:
        name: Row label.
        slow: Whether to run it for fewer episode pairs.
    """

    def __init__(self, name: str, slow: bool = False) -> None:
        self.name = name
        self.slow = slow

    def start(self, env: GoalEnvCore) -> tuple[GoalEnvCore, Hook]:
        """Prepares the idea for ``env`` (or an environment of its own).

        Returns:
            The environment to step and the hook to call after every control step.
        """
        raise NotImplementedError

    def stop(self) -> None:
        """Finishes pending work and releases what :meth:`start` took."""


class Naive(Idea):
    """``getCameraImage`` straight on the physics server."""

    def __init__(self, name: str, renderer: int, flags: int = 0, **kwargs: float) -> None:
        super().__init__(name, slow=True)
        self._renderer = renderer
        self._flags = flags
        self._kwargs = kwargs

    def start(self, env: GoalEnvCore) -> tuple[GoalEnvCore, Hook]:
        client = env._sim._id
        eye, target = CONFIG.position, CONFIG.target
        view = pybullet.computeViewMatrix(eye, target, CONFIG.up)
        projection = pybullet.computeProjectionMatrixFOV(
            CONFIG.fov_deg, CONFIG.width / CONFIG.height, CONFIG.near, CONFIG.far
        )

        def hook() -> None:
            pybullet.getCameraImage(
                CONFIG.width,
                CONFIG.height,
                view,
                projection,
                renderer=self._renderer,
                flags=self._flags,
                physicsClientId=client,
                **self._kwargs,
            )

        return env, hook


class Sync(Idea):
    """The product camera, capturing on the stepping thread."""

    def __init__(self, name: str, config: CameraConfig, slow: bool = False) -> None:
        super().__init__(name, slow)
        self._config = config
        self._camera: Camera | None = None

    def start(self, env: GoalEnvCore) -> tuple[GoalEnvCore, Hook]:
        self._camera = Camera(env._sim, self._config)
        return env, self._camera.capture

    def stop(self) -> None:
        if self._camera is not None:
            self._camera.close()


class Styled(Sync):
    """The product camera with an appearance drawn anew at every episode's first frame."""

    def __init__(self, name: str, ranges: AppearanceRanges) -> None:
        super().__init__(name, CONFIG)
        self._ranges = ranges

    def start(self, env: GoalEnvCore) -> tuple[GoalEnvCore, Hook]:
        camera = self._camera = Camera(env._sim, self._config)
        rng = np.random.default_rng(0)
        colours = {"object": (0.1, 0.1, 0.9, 1.0), "table": (0.95,) * 3 + (1.0,)}
        frames = 0

        def hook() -> None:
            nonlocal frames
            if frames % EPISODE_STEPS == 0:
                camera.set_appearance(self._ranges.sample(rng, colours))
            frames += 1
            camera.capture()

        return env, hook


class Threaded(Idea):
    """Poses read on the stepping thread, the frame drawn by a second thread."""

    def start(self, env: GoalEnvCore) -> tuple[GoalEnvCore, Hook]:
        self._camera = Camera(env._sim, CONFIG)
        renderer = self._camera._renderer
        assert renderer is not None
        self._requests: queue.Queue = queue.Queue()
        self._done: queue.Queue = queue.Queue()
        self._pending = False

        def work() -> None:
            while (frames := self._requests.get()) is not None:
                rgba, depth = renderer.draw(*frames)
                self._done.put((rgb_from_packed(rgba), depth.copy()))

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()

        def hook() -> None:
            if self._pending:
                self._done.get()
            self._requests.put(self._camera._frames())
            self._pending = True

        return env, hook

    def stop(self) -> None:
        if self._pending:
            self._done.get()
        self._requests.put(None)
        self._thread.join()
        self._camera.close()


class Pipelined(Idea):
    """The product camera with a worker process: frame k is drawn while step k + 1 runs."""

    def __init__(self, name: str, worker_cpu: int | None) -> None:
        super().__init__(name)
        self._config = replace(CONFIG, worker_process=True, worker_cpu=worker_cpu)
        self._affinity: set[int] | None = None

    def start(self, env: GoalEnvCore) -> tuple[GoalEnvCore, Hook]:
        if self._config.worker_cpu is not None:
            # Keep the stepping process off the worker's CPU, as a deployment pinning it would.
            self._affinity = os.sched_getaffinity(0)
            os.sched_setaffinity(0, self._affinity - {self._config.worker_cpu})
        self._camera = Camera(env._sim, self._config)
        self._pending = False

        def hook() -> None:
            if self._pending:
                self._camera.collect()
            self._camera.request()
            self._pending = True

        return env, hook

    def stop(self) -> None:
        if self._pending:
            self._camera.collect()
        self._camera.close()
        if self._affinity is not None:
            os.sched_setaffinity(0, self._affinity)


class Egl(Naive):
    """Hardware OpenGL through the EGL plugin, in an environment of its own."""

    def start(self, env: GoalEnvCore) -> tuple[GoalEnvCore, Hook]:
        self._env = GoalEnvCore(env.spec.task)
        self._env.reset(seed=0)
        self._plugin = -1
        try:
            import pkgutil

            loader = pkgutil.get_loader("eglRenderer")
            if loader is not None:
                self._plugin = pybullet.loadPlugin(
                    loader.get_filename(), "_eglRendererPlugin", physicsClientId=self._env._sim._id
                )
        except Exception:  # noqa: BLE001 - any failure means the plugin is unavailable
            self._plugin = -1
        if self._plugin < 0:
            raise RuntimeError("the EGL plugin did not load")
        return super().start(self._env)

    def stop(self) -> None:
        self._env.close()


def _ideas() -> list[Idea]:
    tiny = pybullet.ER_TINY_RENDERER
    fidelities = ("visual", "collision", "primitive")
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    return [
        Naive("naive: TinyRenderer on the physics server", tiny),
        Naive(
            "naive + no segmentation, no shadow, no lighting",
            tiny,
            pybullet.ER_NO_SEGMENTATION_MASK,
            shadow=0,
            lightAmbientCoeff=1.0,
            lightDiffuseCoeff=0.0,
            lightSpecularCoeff=0.0,
        ),
        *(
            Sync(
                f"copy, whole scene each frame, {fidelity}",
                replace(CONFIG, fidelity=fidelity, cache_background=False),
                slow=fidelity == "visual",
            )
            for fidelity in fidelities
        ),
        *(
            Sync(
                f"cached background + window, {fidelity}",
                replace(CONFIG, fidelity=fidelity),
                slow=fidelity == "visual",
            )
            for fidelity in fidelities
        ),
        Styled(
            "cached, collision, varied light and colours",
            AppearanceRanges(light=True, colours=True),
        ),
        Styled(
            "  the same with shadows",
            AppearanceRanges(light=True, colours=True, shadows=True),
        ),
        Threaded("cached, primitive, drawn by a thread"),
        Pipelined("cached, primitive, drawn by a worker process", None),
        *(
            [Pipelined(f"  the same, worker alone on CPU {cpus[-1]}", cpus[-1])]
            if len(cpus) > 1
            else []
        ),
        # Last: the plugin stays loaded in the process.
        Egl("naive: hardware OpenGL through EGL", pybullet.ER_BULLET_HARDWARE_OPENGL),
    ]


def _episode(env: GoalEnvCore, hook: Hook | None, actions: np.ndarray, seed: int) -> float:
    """Seconds per control step of one episode (reset included), hook after every step."""
    start = time.perf_counter()
    env.reset(seed=seed)
    for action in actions:
        env.step(action)
        if hook is not None:
            hook()
    return (time.perf_counter() - start) / len(actions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="pick_and_place")
    parser.add_argument("--pairs", type=int, default=10, help="episode pairs per idea")
    parser.add_argument("--slow-pairs", type=int, default=2, help="episode pairs for slow ideas")
    options = parser.parse_args()

    env = GoalEnvCore(options.task)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    print(
        f"{options.task}, {CONFIG.width}x{CONFIG.height} RGB-D every control step, "
        f"{os.cpu_count()} CPUs, {platform.processor() or platform.machine()}"
    )
    print(f"{'idea':<50} {'ms/frame':>9} {'(step+camera)/step':>19} {'step ms':>8}")
    baselines: list[float] = []
    for idea in _ideas():
        try:
            idea_env, hook = idea.start(env)
        except RuntimeError as error:
            print(f"{idea.name:<50} {'n/a':>9}   ({error})")
            continue
        on: list[float] = []
        off: list[float] = []
        try:
            hook()  # the first frame builds caches: not a per-frame cost
            for pair in range(options.slow_pairs if idea.slow else options.pairs):
                actions = rng.uniform(-1.0, 1.0, (EPISODE_STEPS, idea_env.spec.action_dim))
                seed = int(rng.integers(1 << 31))
                # Alternate which run goes first, so that drifting load hits both alike.
                for with_camera in (pair % 2 == 0, pair % 2 == 1):
                    runs = on if with_camera else off
                    runs.append(_episode(idea_env, hook if with_camera else None, actions, seed))
        finally:
            idea.stop()
        baselines.extend(off)
        extra = statistics.median(a - b for a, b in zip(on, off, strict=True))
        ratio = statistics.median(a / b for a, b in zip(on, off, strict=True))
        step = statistics.median(off)
        print(f"{idea.name:<50} {1e3 * extra:>9.2f} {ratio:>19.2f} {1e3 * step:>8.2f}")
    print(
        "ms/frame and the ratio are medians over episode pairs, with and without the camera, of "
        f"{EPISODE_STEPS} steps each; step ms: camera off (median over all ideas "
        f"{1e3 * statistics.median(baselines):.2f})"
    )
    env.close()


if __name__ == "__main__":
    main()
