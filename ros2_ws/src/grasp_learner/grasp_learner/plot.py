"""``plot``: learning curves of one or more training runs as a PNG.

Reads each run's ``progress.csv``, aligns the runs by epoch and draws the median across runs
with the interquartile range as a band, against the epoch or the env steps; several labelled
groups of runs (e.g. the seeds of two settings) share one figure, and reference levels are
drawn as dashed lines::

    ros2 run grasp_learner plot RUN_DIR [RUN_DIR ...] -o success.png [--metric test_success_rate]
    ros2 run grasp_learner plot --group demos RUN_A RUN_B --group scratch RUN_C RUN_D
        --x env_steps --reference "0.931:seed report" -o success.png   (one command line)

Several ``--metric`` options draw one panel each, side by side (e.g. success and damage rate);
a group whose runs log no value of a metric (``test_damage_rate`` of a rigid task) is left out
of that panel.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from grasp_learner.run_dir import PROGRESS_FILE

DEFAULT_METRIC = "test_success_rate"


class PlotError(ValueError):
    """A run's progress log is missing, empty or lacks the requested metric."""


def _progress_path(run: Path) -> Path:
    return run if run.is_file() or run.suffix == ".csv" else run / PROGRESS_FILE


def read_curve(
    run: Path | str, metric: str = DEFAULT_METRIC, missing_ok: bool = False
) -> dict[int, float]:
    """Reads one run's metric per epoch.

    Args:
        run: A run directory (holding ``progress.csv``) or the CSV file itself.
        metric: Column to read.
        missing_ok: Return no values, rather than raise, if the log has no such column (a
            log written before the metric existed).

    Returns:
        The metric's value for every epoch logged, keyed by epoch; epochs whose cell is empty
        (a metric the run's task does not have) are left out.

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
    if missing_ok and "epoch" in columns and metric not in columns:
        return {}
    if "epoch" not in columns or metric not in columns:
        missing = metric if "epoch" in columns else "epoch"
        raise PlotError(f"{path} has no '{missing}' column; columns: {columns}")
    curve: dict[int, float] = {}
    for line, row in enumerate(rows, start=2):
        if row[metric] in ("", None):
            continue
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
    x_axis: str = "epoch",
    references: list[tuple[float, str]] = (),
) -> None:
    """The median curve of the runs with its band: :func:`plot_groups` with one group."""
    plot_groups({"": list(runs)}, output, metric, title, x_axis, references)


def plot_groups(
    groups: dict[str, list[Path | str]],
    output: Path | str,
    metric: str | Sequence[str] = DEFAULT_METRIC,
    title: str | None = None,
    x_axis: str = "epoch",
    references: list[tuple[float, str]] = (),
) -> None:
    """Draws one median curve with its interquartile band per group of runs, as a PNG.

    Args:
        groups: Label to the runs (e.g. the seeds of one setting) it summarises; a single
            group may have the empty label. Runs are run directories or progress CSV files.
        output: PNG file to write.
        metric: ``progress.csv`` column to plot, or several: one panel each, side by side.
        title: Figure title; by default it names the metric and the number of runs.
        x_axis: ``epoch``, or ``env_steps`` (the median over the runs of each epoch's count).
        references: Horizontal lines to draw (in the first panel), as (value, label).

    Raises:
        PlotError: If a run's progress log cannot be used, ``x_axis`` is unknown, or no run
            has a value of a metric.
    """
    if x_axis not in X_AXES:
        raise PlotError(f"x axis must be one of {list(X_AXES)}, got '{x_axis}'")
    metrics = [metric] if isinstance(metric, str) else list(metric)
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    # Beyond a few labels the legend would cover the curves, which fill a rate's whole range:
    # it goes under the axes then, and the figure grows to hold it.
    entries = len(groups) + len(references)
    below = entries > LEGEND_BESIDE
    height = 4.2 + (0.2 * entries + 0.4 if below else 0.0)
    figure, panels = plt.subplots(
        1, len(metrics), figsize=(6.4 * len(metrics), height), dpi=100, squeeze=False
    )
    try:
        for index, (name, axes) in enumerate(zip(metrics, panels[0], strict=True)):
            counts = _draw_panel(
                axes, groups, name, x_axis, references if index == 0 else (), below
            )
            if len(metrics) == 1:
                axes.set_title(title or f"{name.replace('_', ' ')}: median over {counts}")
        if len(metrics) > 1 and title:
            figure.suptitle(title)
        figure.tight_layout()
        figure.savefig(output, format="png")
    finally:
        plt.close(figure)


def _draw_panel(
    axes,
    groups: dict[str, list[Path | str]],
    metric: str,
    x_axis: str,
    references,
    legend_below: bool = False,
) -> str:
    """Draws one metric's curves of every group that has it; says how many runs were drawn."""
    label = metric.replace("_", " ")
    counts = []
    for index, (name, runs) in enumerate(groups.items()):
        color = f"C{index}"  # a group keeps its colour in every panel
        curves = [c for c in (read_curve(run, metric, missing_ok=True) for run in runs) if c]
        if curves:
            epochs, (low, median, high) = aggregate(curves)
            x = epochs
            if x_axis == "env_steps":
                steps_epochs, steps = aggregate([read_curve(run, "env_steps") for run in runs])
                by_epoch = dict(zip(steps_epochs.tolist(), steps[1], strict=True))
                x = np.array([by_epoch[int(epoch)] for epoch in epochs])
            runs_text = f"{len(curves)} run" + ("s" if len(curves) != 1 else "")
            counts.append(runs_text)
            prefix = f"{name}: " if name else ""
            axes.fill_between(x, low, high, alpha=0.25, linewidth=0, color=color)
            axes.plot(
                x,
                median,
                color=color,
                marker="o" if len(x) < 20 else None,
                markersize=3,
                label=f"{prefix}median of {runs_text}, IQR shaded",
            )
    if not counts:
        for runs in groups.values():
            for run in runs:
                read_curve(run, metric)  # says what the first log without it lacks
        raise PlotError(f"no run logs a value of '{metric}'")
    for value, text in references:
        axes.axhline(value, color="0.3", linestyle="--", linewidth=1, label=text or None)
    axes.set_xlabel(X_AXES[x_axis])
    axes.set_ylabel(label)
    if metric.endswith("_rate"):
        axes.set_ylim(-0.02, 1.02)
    axes.grid(True, alpha=0.3)
    if legend_below:
        axes.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize="small")
    else:
        axes.legend(loc="best", fontsize="small")
    return ", ".join(counts)


LEGEND_BESIDE = 3
"""Most legend entries drawn inside the axes; more go under them."""

X_AXES = {"epoch": "epoch", "env_steps": "training env steps"}
"""The x axes a plot can have, and their labels."""


def _reference(text: str) -> tuple[float, str]:
    """Reads ``VALUE`` or ``VALUE:LABEL`` (a ``--reference`` line)."""
    value, _, label = text.partition(":")
    try:
        return float(value), label
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected VALUE or VALUE:LABEL, got '{text}'") from None


def _parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="plot",
        description="Median learning curve (with interquartile band) of training runs.",
    )
    parser.add_argument("runs", nargs="*", metavar="RUN_DIR", help="run directory or progress CSV")
    parser.add_argument(
        "--group",
        nargs="+",
        action="append",
        default=[],
        metavar=("LABEL", "RUN_DIR"),
        help="a labelled curve of its own over these runs (repeatable), e.g. the seeds of one "
        "setting",
    )
    parser.add_argument("-o", "--output", required=True, help="PNG file to write")
    parser.add_argument(
        "--metric",
        action="append",
        help=f"progress.csv column (default {DEFAULT_METRIC}); repeat it for a panel per metric",
    )
    parser.add_argument("--x", dest="x_axis", choices=list(X_AXES), default="epoch")
    parser.add_argument(
        "--reference",
        type=_reference,
        action="append",
        default=[],
        metavar="VALUE[:LABEL]",
        help="a dashed horizontal line, e.g. '0.931:seed report' (repeatable)",
    )
    parser.add_argument("--title", help="figure title")
    options = parser.parse_args(argv)
    if any(len(group) < 2 for group in options.group):
        parser.error("--group takes a label and at least one run")
    if not options.runs and not options.group:
        parser.error("give runs, or --group LABEL RUN_DIR ...")
    options.metric = options.metric or [DEFAULT_METRIC]
    return options


def main(args: list[str] | None = None) -> int:
    options = _parse_args(sys.argv[1:] if args is None else args)
    groups = {"": options.runs} if options.runs else {}
    groups.update({group[0]: group[1:] for group in options.group})
    runs = sum(len(group) for group in groups.values())
    try:
        plot_groups(
            groups, options.output, options.metric, options.title, options.x_axis, options.reference
        )
    except PlotError as error:
        print(f"plot: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"plot: cannot write {options.output}: {error.strerror or error}", file=sys.stderr)
        return 2
    print(f"plot: wrote {options.output} ({runs} run(s), {', '.join(options.metric)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
