"""``plot``: learning curves of one or more training runs as a PNG.

Reads each run's ``progress.csv``, aligns the runs by epoch and draws the median across runs
with the interquartile range as a band, against the epoch::

    ros2 run grasp_learner plot RUN_DIR [RUN_DIR ...] -o success.png [--metric test_success_rate]
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from grasp_learner.run_dir import PROGRESS_FILE

DEFAULT_METRIC = "test_success_rate"


class PlotError(ValueError):
    """A run's progress log is missing, empty or lacks the requested metric."""


def _progress_path(run: Path) -> Path:
    return run if run.is_file() or run.suffix == ".csv" else run / PROGRESS_FILE


def read_curve(run: Path | str, metric: str = DEFAULT_METRIC) -> dict[int, float]:
    """Reads one run's metric per epoch.

    Args:
        run: A run directory (holding ``progress.csv``) or the CSV file itself.
        metric: Column to read.

    Returns:
        The metric's value for every epoch logged, keyed by epoch.

    Raises:
        PlotError: If the file is missing or unreadable, has no rows, or lacks the column.
    """
    path = _progress_path(Path(run))
    try:
        with path.open(newline="") as stream:
            reader = csv.DictReader(stream)
            rows = list(reader)
            columns = reader.fieldnames or []
    except OSError as error:
        raise PlotError(f"cannot read {path}: {error.strerror or error}") from None
    if not rows:
        raise PlotError(f"{path} has no epochs logged")
    if "epoch" not in columns or metric not in columns:
        missing = metric if "epoch" in columns else "epoch"
        raise PlotError(f"{path} has no '{missing}' column; columns: {columns}")
    curve: dict[int, float] = {}
    for line, row in enumerate(rows, start=2):
        try:
            curve[int(row["epoch"])] = float(row[metric])
        except (TypeError, ValueError):
            raise PlotError(f"{path}:{line}: not a number in 'epoch' or '{metric}'") from None
    return curve


def aggregate(curves: list[dict[int, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Aligns curves by epoch and takes quartiles across them.

    An epoch that only some runs reached is summarised over those runs.

    Args:
        curves: One ``{epoch: value}`` mapping per run.

    Returns:
        The sorted epochs (E,) and the 25th, 50th and 75th percentiles (3, E).
    """
    epochs = np.array(sorted(set().union(*curves)), dtype=np.int64)
    values = np.full((len(curves), len(epochs)), np.nan)
    index = {int(epoch): i for i, epoch in enumerate(epochs)}
    for run, curve in enumerate(curves):
        for epoch, value in curve.items():
            values[run, index[epoch]] = value
    return epochs, np.nanpercentile(values, [25.0, 50.0, 75.0], axis=0)


def plot_runs(
    runs: list[Path | str],
    output: Path | str,
    metric: str = DEFAULT_METRIC,
    title: str | None = None,
) -> None:
    """Draws the median curve of the runs with its interquartile band and saves it as a PNG.

    Args:
        runs: Run directories or progress CSV files.
        output: PNG file to write.
        metric: ``progress.csv`` column to plot.
        title: Figure title; by default it names the metric and the number of runs.

    Raises:
        PlotError: If a run's progress log cannot be used.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    curves = [read_curve(run, metric) for run in runs]
    epochs, (low, median, high) = aggregate(curves)
    label = metric.replace("_", " ")
    figure, axes = plt.subplots(figsize=(6.0, 4.0), dpi=100)
    try:
        axes.fill_between(epochs, low, high, alpha=0.3, linewidth=0, label="interquartile range")
        axes.plot(epochs, median, marker="o" if len(epochs) < 20 else None, label="median")
        axes.set_xlabel("epoch")
        axes.set_ylabel(label)
        if metric.endswith("success_rate"):
            axes.set_ylim(-0.02, 1.02)
        runs_text = f"{len(curves)} run" + ("s" if len(curves) != 1 else "")
        axes.set_title(title or f"{label}: median over {runs_text}")
        axes.grid(True, alpha=0.3)
        axes.legend(loc="best")
        figure.tight_layout()
        figure.savefig(output, format="png")
    finally:
        plt.close(figure)


def _parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="plot",
        description="Median learning curve (with interquartile band) of training runs.",
    )
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run directory or progress CSV")
    parser.add_argument("-o", "--output", required=True, help="PNG file to write")
    parser.add_argument(
        "--metric", default=DEFAULT_METRIC, help=f"progress.csv column (default {DEFAULT_METRIC})"
    )
    parser.add_argument("--title", help="figure title")
    return parser.parse_args(argv)


def main(args: list[str] | None = None) -> int:
    options = _parse_args(sys.argv[1:] if args is None else args)
    try:
        plot_runs(options.runs, options.output, options.metric, options.title)
    except PlotError as error:
        print(f"plot: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"plot: cannot write {options.output}: {error.strerror or error}", file=sys.stderr)
        return 2
    print(f"plot: wrote {options.output} ({len(options.runs)} run(s), {options.metric})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
