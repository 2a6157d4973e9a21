"""Wall-clock to reach a success rate: our learner against stable-baselines3 DDPG + HER.

Runs, one after the other in one invocation and with the same wall-clock budget:

1. our learner through ROS, ``scripts/run_local.py`` (sim node(s) and the learner as separate
   processes over DDS, in a ROS domain of its own), stopped with SIGINT at the budget; its
   curve is the run's ``progress.csv``, one test success rate per epoch;
2. stable-baselines3's DDPG + HerReplayBuffer on the matching panda-gym task
   (``Panda<Task>-v3``), in a separate benchmark environment that has stable-baselines3 and
   panda-gym (never the project's), through ``benchmarks/sb3_worker.py``.

It prints both curves (wall-clock, env steps, test success rate), the final and best success
of each, the wall-clock each took to first reach a set of success levels (and the best level
both reached) with the ratio SB3 / ours, and env steps per second.

Usage::

    ./grasp bench sb3 --task push --budget-s 1500 [--envs 2] [--seed 0]
        [--bench-python /tmp/bench/bin/python] [--out DIR] [name:=value ...]

``name:=value`` pairs are learner parameters, as for ``./grasp train``; they override the preset
(``--preset``, by default the task's) for our learner, and SB3's hyperparameters are derived
from the same config: ``hidden_sizes`` as ``net_arch``, ``batch_size``, ``gamma``,
``tau = 1 - polyak``, ``actor_lr`` as the one learning rate, ``buffer_size``, ``replay_k`` as
``n_sampled_goal`` (future strategy), Gaussian action noise of ``noise_eps``, ``norm_clip``,
``n_test_rollouts`` test episodes, ``torch_threads``. SB3 keeps its usual schedule of one
gradient step per env step; ``sb3_worker.py`` says what cannot be matched and why, and
``--sb3-args='--no-normalize --train-freq 2'`` passes it other settings.

What is counted alike: both clocks start when training starts (after the processes are up and
connected, the models built) and include the test episodes; both test with deterministic
actions for the task's 50 steps and score success at the last step. The project's sim and
panda-gym are different simulators of the same tasks (``bench_env.py`` compares their speed).
SB3 is evaluated on the same wall-clock cadence as our epochs (the median of our epoch
durations, unless ``--eval-every-s``), so both curves have the same time resolution; a level
counts as reached at the end of the first evaluation that meets it.

The benchmark Python is ``--bench-python``, else ``$GRASP_BENCH_PYTHON``, else
``/tmp/bench/bin/python`` (the recipe for the benchmark environment in docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import platform
import shlex
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from grasp_learner.config import DDPGHERConfig, make_config
from grasp_learner.run_dir import CONFIG_FILE, PROGRESS_FILE
from grasp_runtime.domains import isolate

ROOT = Path(__file__).resolve().parents[1]


def shown(command: list[str]) -> str:
    """A command line as printed: the checkout's files relative to it, as a user types them."""
    return " ".join(
        str(Path(arg).relative_to(ROOT))
        if Path(arg).is_absolute() and Path(arg).is_relative_to(ROOT)
        else arg
        for arg in command
    )


WORKER = ROOT / "benchmarks" / "sb3_worker.py"
RUN_LOCAL = ROOT / "scripts" / "run_local.py"
DEFAULT_BENCH_PYTHON = "/tmp/bench/bin/python"
TASKS = ("reach", "push", "slide", "pick_and_place")
DEFAULT_LEVELS = (0.5, 0.8, 0.9)
# Starting the processes and connecting over DDS (ours), importing torch and building the model
# (SB3) take seconds; this is how long either may take before its run counts as failed.
STARTUP_TIMEOUT_S = 180.0
# run_local.py gives its children 10 s to stop after SIGINT.
STOP_TIMEOUT_S = 30.0
POLL_S = 0.25


@dataclass
class Point:
    """One evaluation: training wall-clock and env steps so far, and the test success rate."""

    wall_time: float
    env_steps: int
    success: float
    updates: int


@dataclass
class Curve:
    """One learner's evaluations, in order."""

    name: str
    points: list[Point] = field(default_factory=list)
    interrupted: bool = False

    def best(self) -> float:
        return max((p.success for p in self.points), default=math.nan)

    def final(self) -> float:
        return self.points[-1].success if self.points else math.nan

    def first_reach(self, level: float) -> float | None:
        """Wall-clock at the end of the first evaluation with success >= level, if any."""
        return next((p.wall_time for p in self.points if p.success >= level), None)

    def steps_per_s(self) -> float:
        last = self.points[-1] if self.points else None
        return last.env_steps / last.wall_time if last and last.wall_time > 0 else math.nan

    def updates_per_step(self) -> float:
        last = self.points[-1] if self.points else None
        return last.updates / last.env_steps if last and last.env_steps > 0 else math.nan


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", choices=TASKS, default="reach")
    parser.add_argument("--budget-s", type=float, required=True, help="training wall-clock, each")
    parser.add_argument("--preset", help="our learner's preset (default: the task's)")
    parser.add_argument(
        "--bench-python",
        default=os.environ.get("GRASP_BENCH_PYTHON", DEFAULT_BENCH_PYTHON),
        help="python of the benchmark environment with stable-baselines3 and panda-gym "
        f"(default: $GRASP_BENCH_PYTHON, else {DEFAULT_BENCH_PYTHON})",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=int, default=1, help="our sim nodes (default 1)")
    parser.add_argument("--sb3-envs", type=int, default=1, help="SB3 training envs (default 1)")
    parser.add_argument(
        "--torch-threads", type=int, help="torch threads of both (default: the preset's)"
    )
    parser.add_argument(
        "--domain-id", type=int, help="ROS_DOMAIN_ID of our run (default: a free one)"
    )
    parser.add_argument(
        "--eval-every-s", type=float, help="SB3's evaluation period (default: our epoch's)"
    )
    parser.add_argument(
        "--levels", type=float, nargs="+", default=list(DEFAULT_LEVELS), help="success levels"
    )
    parser.add_argument(
        "--sb3-args", default="", help="extra sb3_worker.py arguments: --sb3-args='--no-normalize'"
    )
    parser.add_argument("--only", choices=("ours", "sb3"), help="run one side only")
    parser.add_argument("--out", type=Path, help="keep runs, logs, curves.json/png here")
    parser.add_argument("params", nargs="*", help="learner parameters as name:=value")
    args = parser.parse_args(argv)
    if args.budget_s <= 0:
        parser.error("--budget-s must be positive")
    if args.envs < 1 or args.sb3_envs < 1:
        parser.error("--envs and --sb3-envs must be at least 1")
    for param in args.params:
        if ":=" not in param:
            parser.error(f"learner parameters are name:=value, got '{param}'")
    return args


def learner_config(args: argparse.Namespace) -> DDPGHERConfig:
    """Our learner's config, as the learner node will build it from the same parameters."""
    fields = {f.name for f in dataclasses.fields(DDPGHERConfig)}
    # The node's own parameters (lockstep_poll, ...) go to it alone.
    overrides: dict[str, object] = {
        name: value
        for name, value in (param.split(":=", 1) for param in args.params)
        if name in fields
    }
    overrides.update(seed=args.seed, n_workers=args.envs)
    if args.torch_threads is not None:
        overrides["torch_threads"] = args.torch_threads
    return make_config(args.preset or args.task, overrides)


def read_progress(path: Path) -> list[Point]:
    """The complete rows of a progress.csv that may still be being written."""
    points = []
    try:
        with path.open(newline="") as stream:
            for row in csv.DictReader(stream):
                try:
                    points.append(
                        Point(
                            float(row["wall_time"]),
                            int(row["env_steps"]),
                            float(row["test_success_rate"]),
                            int(row["updates"]),
                        )
                    )
                except (KeyError, TypeError, ValueError):
                    break  # a row half written
    except FileNotFoundError:
        pass
    return points


def read_sb3_curve(path: Path) -> list[Point]:
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, ValueError):
        return []
    return [
        Point(r["wall_time"], r["env_steps"], r["test_success_rate"], r["updates"])
        for r in data["curve"]
    ]


def stop(process: subprocess.Popen) -> None:
    """SIGINT (a clean stop that keeps the files), then SIGKILL if it does not end."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def log_tail(path: Path, lines: int = 30) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except FileNotFoundError:
        return "(no log)"


def report(name: str, point: Point) -> None:
    print(
        f"[{name}] {point.wall_time:8.1f} s {point.env_steps:9d} steps  success "
        f"{point.success:.2f}",
        flush=True,
    )


def watch(
    name: str,
    process: subprocess.Popen,
    read: Callable[[], list[Point]],
    deadline_of: Callable[[list[Point]], float | None],
    log: Path,
) -> tuple[list[Point], bool]:
    """Follows a training process, reporting new points, until it ends or its deadline passes.

    Args:
        name: Label of the progress lines.
        process: The training process; stopped here with SIGINT at the deadline.
        read: Reads the points written so far.
        deadline_of: ``time.time()`` at which to stop, given the points so far; None while
            training has not started.
        log: The process's output, shown if it fails.

    Returns:
        Every point written, and whether a Ctrl-C cut the run short.
    """
    launched = time.time()
    points: list[Point] = []
    interrupted = False
    try:
        while process.poll() is None:
            for point in read()[len(points) :]:
                report(name, point)
                points.append(point)
            deadline = deadline_of(points)
            if deadline is None and time.time() - launched > STARTUP_TIMEOUT_S:
                print(f"[{name}] training did not start in {STARTUP_TIMEOUT_S:.0f} s")
                break
            if deadline is not None and time.time() >= deadline:
                break
            time.sleep(POLL_S)
    except KeyboardInterrupt:
        print(f"[{name}] interrupted")
        interrupted = True
    finally:
        stop(process)
    for point in read()[len(points) :]:
        report(name, point)
        points.append(point)
    if not points:
        print(f"[{name}] no evaluation recorded (exit status {process.returncode}); log {log}:")
        print(log_tail(log))
    return points, interrupted


def run_ours(args: argparse.Namespace, work: Path) -> Curve:
    """Our learner through ROS sim nodes; the curve is its progress.csv."""
    runs_dir = work / "ours_runs"
    log = work / "ours.log"
    preset = args.preset or args.task
    command = [
        sys.executable,
        str(RUN_LOCAL),
        "--task",
        args.task,
        "--envs",
        str(args.envs),
        f"preset:={preset}",
        f"runs_dir:={runs_dir}",
        # Run past any success target and epoch count: the budget ends the run.
        "success_target:=none",
        "n_epochs:=100000",
        f"seed:={args.seed}",
        *([f"torch_threads:={args.torch_threads}"] if args.torch_threads else []),
        *args.params,
    ]
    env = dict(os.environ)
    if args.domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(args.domain_id)
    domain, _lease = isolate(env)  # held until this function returns, after our run
    print(f"[ours] {shown(command[1:])}  (ROS_DOMAIN_ID={domain}, log {log})")
    with log.open("w") as output:
        process = subprocess.Popen(
            command, env=env, stdout=output, stderr=subprocess.STDOUT, start_new_session=True
        )

    def run_file(name: str) -> Path | None:
        found = sorted(runs_dir.glob(f"*/{name}"))
        return found[-1] if found else None

    def read() -> list[Point]:
        path = run_file(PROGRESS_FILE)
        return read_progress(path) if path else []

    start: dict[str, float] = {}

    def deadline_of(points: list[Point]) -> float | None:
        # The learner's clock starts in Trainer.run, just after it writes the run's config.json,
        # so that is the start until the first record. A record is written (the file's mtime)
        # a little after its wall_time, which dates the start more closely; both err late, and
        # records past the budget are dropped.
        if "exact" not in start and points:
            path = run_file(PROGRESS_FILE)
            if path is not None:
                start["exact"] = path.stat().st_mtime - points[-1].wall_time
        if "config" not in start and run_file(CONFIG_FILE) is not None:
            start["config"] = time.time()
        begun = start.get("exact", start.get("config"))
        return begun + args.budget_s if begun is not None else None

    points, interrupted = watch("ours", process, read, deadline_of, log)
    return Curve("ours", [p for p in points if p.wall_time <= args.budget_s], interrupted)


def run_sb3(
    args: argparse.Namespace, config: DDPGHERConfig, eval_every_s: float, work: Path
) -> Curve:
    """SB3 DDPG + HER in the benchmark environment; the curve is the worker's JSON."""
    out = work / "sb3_curve.json"
    log = work / "sb3.log"
    if config.actor_lr != config.critic_lr:
        print(f"[sb3] one learning rate for both networks: actor_lr {config.actor_lr}")
    command = [
        args.bench_python,
        str(WORKER),
        "--task",
        args.task,
        "--budget-s",
        str(args.budget_s),
        "--out",
        str(out),
        "--eval-every-s",
        f"{eval_every_s:.3f}",
        "--eval-episodes",
        str(config.n_test_rollouts),
        "--seed",
        str(args.seed),
        "--envs",
        str(args.sb3_envs),
        "--torch-threads",
        str(config.torch_threads),
        "--net-arch",
        *map(str, config.hidden_sizes),
        "--batch-size",
        str(config.batch_size),
        "--gamma",
        str(config.gamma),
        "--tau",
        f"{1.0 - config.polyak:.6g}",
        "--learning-rate",
        str(config.actor_lr),
        "--buffer-size",
        str(config.buffer_size),
        "--n-sampled-goal",
        str(config.replay_k),
        "--noise-std",
        str(config.noise_eps * config.max_u),
        "--norm-clip",
        str(config.norm_clip),
        *shlex.split(args.sb3_args),
    ]
    print(f"[sb3] {shown(command[1:])}  (log {log})")
    with log.open("w") as output:
        process = subprocess.Popen(
            command, stdout=output, stderr=subprocess.STDOUT, start_new_session=True
        )
    launched = time.time()

    def deadline_of(points: list[Point]) -> float | None:
        # The worker stops itself at the budget; this only catches a worker that hangs.
        return launched + STARTUP_TIMEOUT_S + 1.5 * args.budget_s

    points, interrupted = watch("sb3", process, lambda: read_sb3_curve(out), deadline_of, log)
    return Curve("sb3", [p for p in points if p.wall_time <= args.budget_s], interrupted)


def sb3_eval_period(args: argparse.Namespace, ours: Curve) -> float:
    """SB3's evaluation period: ours, the median epoch duration, unless given."""
    if args.eval_every_s:
        return args.eval_every_s
    times = [0.0, *(p.wall_time for p in ours.points)]
    durations = [b - a for a, b in zip(times, times[1:], strict=False)]
    return statistics.median(durations) if durations else args.budget_s / 20


def fmt_time(seconds: float | None, budget: float) -> str:
    return f"{seconds:.1f}" if seconds is not None else f">{budget:.0f}"


def fmt_ratio(sb3: float | None, ours: float | None, budget: float) -> str:
    """SB3 time / our time; a bound where one side never reached the level."""
    if sb3 is not None and ours is not None:
        return f"{sb3 / ours:.2f}"
    if ours is not None:
        return f">{budget / ours:.2f}"
    if sb3 is not None:
        return f"<{sb3 / budget:.2f}"
    return "n/a"


def print_curves(curves: list[Curve]) -> None:
    print("\nTest success rate by training wall-clock")
    print("  ".join(f"{c.name + ' s':>8} {'steps':>9} {'success':>7}" for c in curves))
    for row in range(max((len(c.points) for c in curves), default=0)):
        cells = []
        for curve in curves:
            if row < len(curve.points):
                p = curve.points[row]
                cells.append(f"{p.wall_time:8.1f} {p.env_steps:9d} {p.success:7.2f}")
            else:
                cells.append(" " * 26)
        print("  ".join(cells).rstrip())


def print_summary(curves: dict[str, Curve], levels: list[float], budget: float) -> None:
    print("\nSummary")
    print(f"{'':28}" + "".join(f"{name:>10}" for name in curves))
    rows: list[tuple[str, Callable[[Curve], str]]] = [
        ("evaluations", lambda c: str(len(c.points))),
        ("final success", lambda c: f"{c.final():.2f}"),
        ("best success", lambda c: f"{c.best():.2f}"),
        ("env steps/s", lambda c: f"{c.steps_per_s():.0f}"),
        ("gradient updates / env step", lambda c: f"{c.updates_per_step():.2f}"),
    ]
    for label, cell in rows:
        print(f"{label:28}" + "".join(f"{cell(c):>10}" for c in curves.values()))
    if set(curves) != {"ours", "sb3"}:
        return
    ours, sb3 = curves["ours"], curves["sb3"]
    both = min(ours.best(), sb3.best())
    levels = sorted(set(levels))
    common = both > 0 and both not in levels
    if common:
        levels.append(both)
    print(f"\nWall-clock (s) to first reach a success level (budget {budget:.0f} s)")
    print(f"{'level':>16} {'ours':>8} {'sb3':>8} {'sb3/ours':>9}")
    for level in levels:
        label = f"{level:.2f}" + (" (best both)" if common and level == both else "")
        t_ours, t_sb3 = ours.first_reach(level), sb3.first_reach(level)
        print(
            f"{label:>16} {fmt_time(t_ours, budget):>8} {fmt_time(t_sb3, budget):>8} "
            f"{fmt_ratio(t_sb3, t_ours, budget):>9}"
        )


def save_plot(curves: list[Curve], task: str, path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(matplotlib not installed: no plot)")
        return
    figure, axes = plt.subplots(figsize=(7, 4))
    for curve in curves:
        axes.plot(
            [p.wall_time for p in curve.points],
            [p.success for p in curve.points],
            marker="o",
            markersize=3,
            label=curve.name,
        )
    axes.set(xlabel="training wall-clock (s)", ylabel="test success rate", ylim=(-0.02, 1.02))
    axes.set_title(f"{task}: ours vs stable-baselines3 DDPG + HER")
    axes.grid(alpha=0.3)
    axes.legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    print(f"plot: {path}")


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    # Ctrl-C or a kill stops the running side cleanly (its children are in sessions of their
    # own, so the signal reaches them from here only), also where SIGINT came in ignored.
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    config = learner_config(args)
    if config.replay_strategy != "future":
        print("SB3's HerReplayBuffer is compared with replay_strategy future only")
        return 2
    if args.only != "ours" and not Path(args.bench_python).exists():
        print(
            f"no benchmark python at {args.bench_python}: make the benchmark environment (see "
            "docs/benchmarks.md) and pass --bench-python or set GRASP_BENCH_PYTHON"
        )
        return 2
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.2f}; task {args.task}, budget {args.budget_s:.0f} s each, "
        f"seed {args.seed}, torch threads {config.torch_threads}"
    )
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        work = args.out
    else:
        work = Path(tempfile.mkdtemp(prefix="bench_sb3-"))
    curves: dict[str, Curve] = {}
    try:
        if args.only != "sb3":
            curves["ours"] = run_ours(args, work)
        if args.only != "ours" and not any(c.interrupted for c in curves.values()):
            period = sb3_eval_period(args, curves.get("ours", Curve("ours")))
            print(f"[sb3] evaluating every {period:.1f} s of training")
            curves["sb3"] = run_sb3(args, config, period, work)
    finally:
        if args.out is None:
            shutil.rmtree(work, ignore_errors=True)
    print_curves(list(curves.values()))
    print_summary(curves, args.levels, args.budget_s)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    if args.out:
        data = {
            "task": args.task,
            "budget_s": args.budget_s,
            "seed": args.seed,
            "config": dataclasses.asdict(config),
            "curves": {
                name: [dataclasses.asdict(p) for p in c.points] for name, c in curves.items()
            },
        }
        (args.out / "curves.json").write_text(json.dumps(data, indent=1))
        save_plot(list(curves.values()), args.task, args.out / "curves.png")
    if any(c.interrupted for c in curves.values()):
        print("(interrupted: the results so far)")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
