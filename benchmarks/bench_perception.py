"""The perception core on the simulator's frames: how far its estimate lies from the ground
truth, how often it says "not seen", and what a frame costs against rendering it.

The scripted expert runs seeded episodes of PickAndPlace (the 4 cm cube) and of the soft task
(the tomato) in-process, the camera at the contract's default view (128x128, 60 degrees, from
(1.5, 0, 0.6) m towards (0.6, 0, 0.1) m in the base frame); every control step's frame goes to
:class:`grasp_perception.estimator.ObjectEstimator`. Frames with the object in the hand (both
finger pads in contact) are counted apart: the fingers hide part of it there, which the
estimator alone does not yet fuse with the hand (their share seen and median error are printed
too). For the others it prints the share seen and the median and 95th percentile of the
position error; for all, the estimate's time per frame against the render's (the baseline: the
same frames, in the same process), beside this machine's reference speed.
The episode seeds (from 20000) are used by no test and no training. With ``--depth-noise``
every task runs again with the depth of a D435-class stereo camera (the sim's ``depth_noise``,
:mod:`grasp_sim.depth_noise`), a row of its own. With ``--variations`` it runs again with the
camera's appearance drawn for every episode (:mod:`grasp_sim.appearance`): the light, the
object's and the table's colours, and shadows; a camera pose off its published one by up to
2 cm and 2 degrees; and all of them with the D435-class depth.

With ``--lockstep N`` it then trains PickAndPlace for N env steps twice through ROS, as
``./grasp train`` does (1 sim node, the learner): without the camera (the baseline) and with
``--object-source camera`` (the sim's camera at the control rate, a perception node, the learner
waiting for each step's estimate), and prints each run's env steps/s and their ratio.

Usage::

    ./grasp bench perception [--episodes 10] [--depth-noise] [--variations] [--lockstep 10000]
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import statistics
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np
from grasp_perception.estimator import (
    CameraView,
    ObjectEstimator,
    ObjectModel,
    back_project,
    quaternion_matrix,
)
from machine import reference_line
from short_training import short_training

from grasp_learner.expert import ScriptedExpert
from grasp_sim.appearance import AppearanceRanges
from grasp_sim.gym_env import register_envs
from grasp_sim.soft_objects import load_presets
from grasp_sim.tasks import FRUIT_COLOUR, OBJECT_COLOUR

EYE, TARGET = (1.5, 0.0, 0.6), (0.6, 0.0, 0.1)
SIZE, FOV = 128, 60.0
FIRST_SEED = 20000
LOOKS = AppearanceRanges(light=True, colours=True, shadows=True)
"""``--variations``' light, colours and shadows."""
POSE_ERROR = AppearanceRanges(camera_position_error=0.02, camera_angle_error=2.0)
"""``--variations``' camera pose error: the issue's 2 cm and 2 degrees."""
IN_HAND_FORCE = 0.05
"""Normal force (N) on each pad above which the object counts as held."""
IN_VIEW_PIXELS = 20
"""Pixels of the object the camera truly sees (:func:`visible_pixels`) from which a frame counts
as one with the object in view; with none it is hidden."""
VISIBLE_DEPTH = 0.005
"""How near (m) a pixel's depth must come to the object's surface along its ray to see it."""


def visible_pixels(
    depth: np.ndarray, view: CameraView, shape: str, size: float, pose: tuple
) -> int:
    """How many pixels truly see the object: their ray meets its shape (the sphere of radius
    ``size``, or the box of edge ``size`` at its pose) and the rendered depth there is the
    surface's, not something in front of it. The ground truth of "in view" and "hidden",
    independent of the estimator's colours; it needs the clean depth and the true camera pose.
    """
    unit = np.ones(np.shape(depth))
    points, _ = back_project(unit, view)
    origin = np.asarray(view.position, dtype=np.float64)
    rays = points - origin  # optical depth 1 along each
    centre, orientation = (np.asarray(v, dtype=np.float64) for v in pose)
    if shape == "sphere":
        offset = origin - centre
        b = rays @ offset
        a = np.einsum("...i,...i->...", rays, rays)
        disc = b * b - a * (offset @ offset - size * size)
        hit = np.where(disc >= 0.0, (-b - np.sqrt(np.maximum(disc, 0.0))) / a, np.inf)
    else:
        rotation = quaternion_matrix(orientation)
        o = rotation.T @ (origin - centre)
        d = rays @ rotation
        with np.errstate(divide="ignore", invalid="ignore"):
            near = (-size / 2 - o) / d
            far = (size / 2 - o) / d
        entry = np.nanmax(np.minimum(near, far), axis=-1)
        leave = np.nanmin(np.maximum(near, far), axis=-1)
        hit = np.where((entry <= leave) & (leave > 0.0), entry, np.inf)
    seen = np.isfinite(hit) & (np.abs(np.asarray(depth, dtype=np.float64) - hit) <= VISIBLE_DEPTH)
    return int(seen.sum())


CASES = {
    "pick_and_place (cube)": ("GraspPickAndPlace-v0", {}, ("box", 0.04, OBJECT_COLOUR[:3])),
    "soft_pick_and_place (tomato)": (
        "GraspSoftPickAndPlace-v0",
        {"soft_object": "tomato"},
        ("sphere", None, FRUIT_COLOUR[:3]),
    ),
}


def run_case(env_id: str, options: dict, model: ObjectModel, episodes: int) -> dict:
    # The ground truth of "in view" needs the depth as rendered and the camera where it says.
    appearance = options.get("appearance")
    truth = not options.get("depth_noise") and (
        appearance is None
        or (appearance.camera_position_error == 0.0 and appearance.camera_angle_error == 0.0)
    )
    in_view = in_view_seen = hidden = hidden_unseen = 0
    env = gymnasium.make(env_id, **options)
    backend = env.unwrapped.backend
    expert = ScriptedExpert(env.unwrapped.task_spec, backend.observation_layout())
    camera = backend.configure_camera(SIZE, SIZE, FOV, EYE, TARGET)
    view = CameraView(camera.k, camera.position, camera.orientation, far=3.0)
    estimator = ObjectEstimator(model)
    errors, held_errors, render_s, estimate_s = [], [], [], []
    free = seen = held = held_seen = 0
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=FIRST_SEED + episode)
            for _ in range(env.unwrapped.task_spec.max_episode_steps):
                start = time.perf_counter()
                images = backend.capture()
                middle = time.perf_counter()
                estimate = estimator.estimate(images.rgb, images.depth, view)
                render_s.append(middle - start)
                estimate_s.append(time.perf_counter() - middle)
                in_hand = all(pad.normal_force > IN_HAND_FORCE for pad in backend.tactile())
                pose = backend.poses()["object"]
                if truth:
                    pixels = visible_pixels(images.depth, view, model.shape, model.size, pose)
                    if pixels >= IN_VIEW_PIXELS:
                        in_view += 1
                        in_view_seen += estimate.seen
                    elif pixels == 0:
                        hidden += 1
                        hidden_unseen += not estimate.seen
                if estimate.seen:
                    error = float(np.linalg.norm(estimate.position - pose[0]))
                    (held_errors if in_hand else errors).append(error)
                if in_hand:
                    held += 1
                    held_seen += estimate.seen
                else:
                    free += 1
                    seen += estimate.seen
                obs, *_ = env.step(expert.act(obs))
    finally:
        env.close()
    return {
        "free": free,
        "seen": seen / max(free, 1),
        "median_mm": 1e3 * statistics.median(errors) if errors else float("nan"),
        "p95_mm": 1e3 * float(np.percentile(errors, 95)) if errors else float("nan"),
        "held": held,
        "held_seen": held_seen / max(held, 1),
        "held_median_mm": 1e3 * statistics.median(held_errors) if held_errors else float("nan"),
        "in_view": in_view if truth else None,
        "in_view_seen": in_view_seen / max(in_view, 1),
        "hidden": hidden if truth else None,
        "hidden_unseen": hidden_unseen / max(hidden, 1),
        "estimate_ms": 1e3 * statistics.median(estimate_s),
        "render_ms": 1e3 * statistics.median(render_s),
    }


def _share(frames: int | None, share: float) -> str:
    return "n/a" if frames is None else f"{frames}, {share:.3f}"


def lockstep_rates(env_steps: int, work: Path) -> dict[str, float]:
    """Env steps/s of PickAndPlace training through ROS without the camera and with the camera
    object source, ``env_steps`` each (whole cycles of 2 episodes).
    """
    cycles = max(1, env_steps // (2 * 50))
    params = ["n_epochs:=1", f"n_cycles:={cycles}", "n_test_rollouts:=1", "seed:=0"]
    rates = {}
    for name, launcher in (("ground truth", []), ("camera", ["--object-source", "camera"])):
        directory = work / name.replace(" ", "_")
        if directory.exists():
            shutil.rmtree(directory)
        last = short_training("pick_and_place", params, directory, launcher)
        rates[name] = last["env_steps_per_s"]
    return rates


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=10, help="expert episodes per task")
    parser.add_argument(
        "--depth-noise", action="store_true", help="each task again with a D435-class depth"
    )
    parser.add_argument(
        "--variations",
        action="store_true",
        help="each task again with varied light, colours and camera pose (and with the depth too)",
    )
    parser.add_argument(
        "--lockstep", type=int, metavar="N", help="train N env steps with and without the camera"
    )
    parser.add_argument(
        "--work", type=Path, default=Path("runs/bench_perception"), help="the --lockstep runs"
    )
    options = parser.parse_args(argv)
    register_envs()
    print(reference_line())
    print(
        "| task | frames, object free | seen | error median | error p95 | frames in hand | "
        "seen in hand | error in hand, median | in view: frames, seen | hidden: frames, not seen | "
        "estimate per frame | render per frame (baseline) | ratio |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    variants: dict[str, dict] = {"": {}}
    if options.depth_noise:
        variants[", D435-class depth"] = {"depth_noise": True}
    if options.variations:
        everything = dataclasses.replace(POSE_ERROR, light=True, colours=True, shadows=True)
        variants[", varied light, colours, shadows"] = {"appearance": LOOKS}
        variants[", camera pose error"] = {"appearance": POSE_ERROR}
        variants[", all of them and D435-class depth"] = {
            "appearance": everything,
            "depth_noise": True,
        }
    cases = [
        (name + suffix, case, extra)
        for suffix, extra in variants.items()
        for name, case in CASES.items()
    ]
    for name, (env_id, env_options, (shape, size, colour)), extra in cases:
        if size is None:
            size = load_presets()[env_options["soft_object"]].radius
        model = ObjectModel(shape, size, colour)
        r = run_case(env_id, {**env_options, **extra}, model, options.episodes)
        print(
            f"| {name} | {r['free']} | {r['seen']:.3f} | {r['median_mm']:.1f} mm | "
            f"{r['p95_mm']:.1f} mm | {r['held']} | {r['held_seen']:.2f} | "
            f"{r['held_median_mm']:.1f} mm | {_share(r['in_view'], r['in_view_seen'])} | "
            f"{_share(r['hidden'], r['hidden_unseen'])} | {r['estimate_ms']:.2f} ms | "
            f"{r['render_ms']:.2f} ms | "
            f"{r['estimate_ms'] / r['render_ms']:.2f}x |",
            flush=True,
        )
    if options.lockstep:
        rates = lockstep_rates(options.lockstep, options.work)
        baseline = rates["ground truth"]
        for name, rate in rates.items():
            print(f"lockstep training, {name}: {rate:.0f} env steps/s ({rate / baseline:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
