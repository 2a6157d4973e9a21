"""Overlapped against sequential updates: the speed of short trainings through ROS.

Run with ``./grasp bench overlap [--task push] [--envs 2] [--rounds 3] [--cycles 12]
[--variant "LABEL=name:=value ..."] [name:=value ...]``.

Each round runs one short training per variant (one epoch of ``--cycles`` cycles of the task's
preset, ``--envs`` sim nodes and the learner as separate processes over DDS), the variants one
after the other, so that load from elsewhere on the machine hits them alike. The baseline is
``sequential`` (``overlap_updates:=false``: the paper's cycle, rollouts then updates); the
default other variant is ``overlapped`` (``overlap_updates:=true``). Prints the median env
steps/s and gradient updates/s of each variant and their ratios to the baseline's.

An overlapped run has no updates in its very first cycle (its buffer is still empty), so it
makes ``n_batches`` fewer updates in the epoch; updates/s accounts for that. Learner parameters
given as ``name:=value`` apply to every variant.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
from pathlib import Path

import psutil
from short_training import short_training

from grasp_runtime.domains import isolate

BASELINE = ("sequential", ["overlap_updates:=false"])


def _variant(text: str) -> tuple[str, list[str]]:
    label, _, params = text.partition("=")
    if not label or not params:
        raise argparse.ArgumentTypeError(f"expected LABEL=name:=value ..., got {text!r}")
    return label, params.split()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="push")
    parser.add_argument("--envs", type=int, default=2, help="sim nodes")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cycles", type=int, default=12, help="cycles of the one epoch")
    parser.add_argument(
        "--variant",
        type=_variant,
        action="append",
        help='compared with the baseline, e.g. "polling=overlap_updates:=true lockstep_poll:=0.002"'
        " (repeatable; default: overlapped=overlap_updates:=true)",
    )
    parser.add_argument("params", nargs="*", help="learner parameters for every variant")
    options = parser.parse_args()
    domain, _lease = isolate()  # a ROS domain of its own, held until the benchmark ends
    print(f"ROS domain {domain}")
    variants = [BASELINE, *(options.variant or [("overlapped", ["overlap_updates:=true"])])]
    common = ["n_epochs:=1", f"n_cycles:={options.cycles}", *options.params]
    out = Path(tempfile.mkdtemp(prefix="bench_overlap-"))
    rows: dict[str, list[dict[str, float]]] = {label: [] for label, _ in variants}
    try:
        for index in range(options.rounds):
            for label, params in variants:
                runs = out / f"{label}-{index}"
                row = short_training(
                    options.task, [*common, *params], runs, ["--envs", str(options.envs)]
                )
                rows[label].append(row)
                print(
                    f"round {index + 1}: {label:12s} {row['env_steps_per_s']:6.0f} env steps/s "
                    f"{row['updates'] / row['wall_time']:6.1f} updates/s",
                    flush=True,
                )
    finally:
        shutil.rmtree(out, ignore_errors=True)

    def medians(label: str) -> tuple[float, float]:
        steps = statistics.median(r["env_steps_per_s"] for r in rows[label])
        updates = statistics.median(r["updates"] / r["wall_time"] for r in rows[label])
        return steps, updates

    base_steps, base_updates = medians(BASELINE[0])
    print(f"\n{'variant':12s} {'env steps/s':>12s} {'ratio':>6s} {'updates/s':>10s} {'ratio':>6s}")
    for label, _ in variants:
        steps, updates = medians(label)
        print(
            f"{label:12s} {steps:12.0f} {steps / base_steps:6.2f} {updates:10.1f} "
            f"{updates / base_updates:6.2f}"
        )
    print(
        f"(medians of {options.rounds} rounds; each a 1-epoch, {options.cycles}-cycle "
        f"'{options.task}' training with {options.envs} sim nodes; baseline "
        f"'{BASELINE[0]}'; {psutil.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.2f})"
    )


if __name__ == "__main__":
    main()
