"""PNG writing and the `plot` executable's learning-curve figure."""

from __future__ import annotations

import io
import struct
import zlib

import numpy as np
import PIL.Image
import pytest

from grasp_bag.images import PNG_SIGNATURE, encode_png, hstack_frames, write_png
from grasp_learner import plot


def _decode_png(data: bytes) -> np.ndarray:
    """Check the chunks of an 8-bit RGB, non-interlaced PNG, then decode it with Pillow."""
    assert data[:8] == PNG_SIGNATURE
    offset, chunks = 8, []
    while offset < len(data):
        (length,) = struct.unpack(">I", data[offset : offset + 4])
        kind = data[offset + 4 : offset + 8]
        body = data[offset + 8 : offset + 8 + length]
        (crc,) = struct.unpack(">I", data[offset + 8 + length : offset + 12 + length])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF
        chunks.append((kind, body))
        offset += 12 + length
    assert chunks[0][0] == b"IHDR" and chunks[-1] == (b"IEND", b"")
    width, height, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    assert (depth, color, interlace) == (8, 2, 0)
    # Scanline filters are the encoder's choice (Pillow picks adaptive ones): leave them to it.
    pixels = np.asarray(PIL.Image.open(io.BytesIO(data)).convert("RGB"))
    assert pixels.shape == (height, width, 3)
    return pixels


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_png_round_trip(tmp_path):
    rgb = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    write_png(tmp_path / "image.png", rgb)
    np.testing.assert_array_equal(_decode_png((tmp_path / "image.png").read_bytes()), rgb)


def test_png_refuses_non_rgb_arrays():
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((4, 4, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="H, W, 3"):
        encode_png(np.zeros((4, 4), dtype=np.uint8))


def test_hstack_frames_places_frames_between_gaps():
    frames = [np.full((3, 4, 3), value, dtype=np.uint8) for value in (10, 20, 30)]
    strip = hstack_frames(frames, gap=2)
    assert strip.shape == (3, 3 * 4 + 2 * 2, 3)
    np.testing.assert_array_equal(strip[:, 0:4], frames[0])
    np.testing.assert_array_equal(strip[:, 6:10], frames[1])
    np.testing.assert_array_equal(strip[:, 12:16], frames[2])
    assert (strip[:, 4:6] == 255).all() and (strip[:, 10:12] == 255).all()
    assert hstack_frames(frames, gap=0).shape == (3, 12, 3)
    with pytest.raises(ValueError, match="no frames"):
        hstack_frames([])


def _write_progress(run_dir, rates) -> None:
    run_dir.mkdir()
    lines = ["epoch,test_success_rate,train_success_rate,mean_q"]
    lines += [f"{epoch},{rate},{rate / 2},-1.5" for epoch, rate in enumerate(rates, start=1)]
    (run_dir / "progress.csv").write_text("\n".join(lines) + "\n")


def test_aggregate_takes_quartiles_per_epoch(tmp_path):
    runs = [tmp_path / name for name in "abc"]
    for run, rates in zip(runs, ([0.0, 0.5, 1.0], [0.2, 0.6], [0.4, 0.7, 0.9]), strict=True):
        _write_progress(run, rates)
    epochs, (low, median, high) = plot.aggregate([plot.read_curve(run) for run in runs])
    np.testing.assert_array_equal(epochs, [1, 2, 3])
    np.testing.assert_allclose(median, [0.2, 0.6, 0.95])
    np.testing.assert_allclose(low, [0.1, 0.55, 0.925])
    np.testing.assert_allclose(high, [0.3, 0.65, 0.975])


def test_plot_writes_a_png_from_three_runs(tmp_path, capsys):
    runs = [tmp_path / f"run{i}" for i in range(3)]
    rng = np.random.default_rng(1)
    for run in runs:
        _write_progress(run, np.clip(np.linspace(0, 1, 10) + rng.normal(0, 0.1, 10), 0, 1))
    output = tmp_path / "success.png"
    assert plot.main([*map(str, runs), "-o", str(output)]) == 0
    width, height = _png_size(output)
    assert width > 100 and height > 100
    assert "success.png" in capsys.readouterr().out
    other = tmp_path / "q.png"
    assert plot.main([str(runs[0] / "progress.csv"), "-o", str(other), "--metric", "mean_q"]) == 0
    assert _png_size(other) == (width, height)


def test_plot_reports_a_missing_file(tmp_path, capsys):
    output = tmp_path / "success.png"
    assert plot.main([str(tmp_path / "nowhere"), "-o", str(output)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("plot: cannot read") and "progress.csv" in err
    assert len(err.strip().splitlines()) == 1 and not output.exists()


def test_plot_reports_an_empty_file_and_an_unknown_metric(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "progress.csv").write_text("")
    assert plot.main([str(tmp_path / "empty"), "-o", str(tmp_path / "x.png")]) == 2
    assert "no epochs logged" in capsys.readouterr().err
    _write_progress(tmp_path / "run", [0.5])
    assert (
        plot.main([str(tmp_path / "run"), "-o", str(tmp_path / "x.png"), "--metric", "nope"]) == 2
    )
    assert "no 'nope' column" in capsys.readouterr().err


def test_plot_draws_labelled_groups_against_env_steps_with_a_reference(tmp_path, capsys):
    runs = []
    for name in ("a1", "a2", "b1"):
        run = tmp_path / name
        run.mkdir()
        lines = ["epoch,test_success_rate,env_steps"]
        lines += [f"{epoch},{epoch / 5},{epoch * 10000}" for epoch in range(1, 6)]
        (run / "progress.csv").write_text("\n".join(lines) + "\n")
        runs.append(str(run))
    output = tmp_path / "groups.png"
    argv = ["--group", "demos", *runs[:2], "--group", "scratch", runs[2], "--x", "env_steps"]
    argv += ["--reference", "0.931:seed report", "-o", str(output)]
    assert plot.main(argv) == 0
    assert "(3 run(s)" in capsys.readouterr().out
    width, height = _png_size(output)
    assert width > 100 and height > 100
    # A run without the env_steps column cannot be drawn against it, and says so.
    _write_progress(tmp_path / "old", [0.5])
    assert plot.main([str(tmp_path / "old"), "--x", "env_steps", "-o", str(output)]) == 2
    assert "no 'env_steps' column" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        plot.main(["--group", "lonely", "-o", str(output)])
    with pytest.raises(SystemExit):
        plot.main(["--reference", "high", "a", "-o", str(output)])


def test_plot_draws_a_panel_per_metric_and_leaves_out_groups_without_one(tmp_path, capsys):
    # A soft task logs its test damage rate each epoch; a rigid task leaves the cell empty.
    columns = "epoch,test_success_rate,test_damage_rate,env_steps"
    soft, rigid = tmp_path / "soft", tmp_path / "rigid"
    for run, damage in ((soft, "0.{}"), (rigid, "")):
        run.mkdir()
        rows = [f"{e},{e / 5},{damage.format(e)},{e * 10000}" for e in range(1, 6)]
        (run / "progress.csv").write_text("\n".join([columns, *rows]) + "\n")
    assert plot.read_curve(rigid, "test_damage_rate") == {}
    assert plot.read_curve(soft, "test_damage_rate") == {e: e / 10 for e in range(1, 6)}
    single, double = tmp_path / "one.png", tmp_path / "two.png"
    argv = ["--group", "soft", str(soft), "--group", "rigid", str(rigid), "-o"]
    assert plot.main([*argv, str(single)]) == 0
    assert plot.main([*argv, str(double), "--metric", "test_success_rate", "--metric",
                      "test_damage_rate", "--title", "soft vs rigid"]) == 0  # fmt: skip
    assert "test_success_rate, test_damage_rate" in capsys.readouterr().out
    (width, height), (wide, high) = _png_size(single), _png_size(double)
    assert high == height and wide == 2 * width
    # So is a log written before the metric existed, without the column at all.
    _write_progress(tmp_path / "old", [0.5, 0.7])
    old = ["--group", "old", str(tmp_path / "old"), "--metric", "test_damage_rate"]
    assert plot.main([*argv, str(double), *old, "--metric", "test_success_rate"]) == 0
    # A metric no run logs a value of is an error, not an empty panel.
    assert plot.main([str(rigid), "-o", str(single), "--metric", "test_damage_rate"]) == 2
    assert "no run logs a value of 'test_damage_rate'" in capsys.readouterr().err


def test_a_long_legend_goes_under_the_axes_and_the_figure_grows_to_hold_it(tmp_path):
    runs = []
    for index in range(plot.LEGEND_BESIDE + 1):
        run = tmp_path / f"run{index}"
        _write_progress(run, [0.1 * index, 0.5, 0.9])
        runs.append(str(run))
    few, many = tmp_path / "few.png", tmp_path / "many.png"
    groups = [arg for index, run in enumerate(runs) for arg in ("--group", f"setting {index}", run)]
    assert plot.main([*groups[: 3 * plot.LEGEND_BESIDE], "-o", str(few)]) == 0
    assert plot.main([*groups, "-o", str(many)]) == 0
    (width, height), (wide, high) = _png_size(few), _png_size(many)
    assert wide == width and high > height
