"""Camera frames to PNG: one image, or an episode's frames side by side as one strip.

Pillow encodes; this module checks that an array is an RGB image and lays frames out.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
"""The first eight bytes of every PNG file."""


def _checked_rgb(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3 or 0 in rgb.shape:
        raise ValueError(
            f"expected a non-empty (H, W, 3) uint8 image, got shape {rgb.shape} of {rgb.dtype}"
        )
    return np.ascontiguousarray(rgb)


def encode_png(rgb: np.ndarray) -> bytes:
    """Encodes an RGB image as PNG bytes.

    Args:
        rgb: Image of shape (H, W, 3), dtype uint8.

    Returns:
        The PNG file's bytes.

    Raises:
        ValueError: If the array is not a non-empty (H, W, 3) uint8 image.
    """
    buffer = io.BytesIO()
    # A (H, W, 3) uint8 array is Pillow's "RGB" mode.
    Image.fromarray(_checked_rgb(rgb)).save(buffer, format="PNG")
    return buffer.getvalue()


def write_png(path: Path | str, rgb: np.ndarray) -> None:
    """Writes an RGB image to a PNG file.

    Args:
        path: File to write (replaced if it exists).
        rgb: Image of shape (H, W, 3), dtype uint8.

    Raises:
        ValueError: If the array is not a non-empty (H, W, 3) uint8 image.
        OSError: If the file cannot be written.
    """
    Path(path).write_bytes(encode_png(rgb))


def hstack_frames(frames: Sequence[np.ndarray], gap: int = 2, fill: int = 255) -> np.ndarray:
    """Places frames side by side, left to right, separated by ``gap`` columns of ``fill``.

    Frames of different heights are top-aligned on a canvas as tall as the tallest.

    Args:
        frames: RGB images, each (H_i, W_i, 3) uint8.
        gap: Width in pixels of the separator between neighbouring frames.
        fill: Grey level of the separators and of any padding.

    Returns:
        The strip, of shape (max H_i, sum W_i + gap * (len(frames) - 1), 3), uint8.

    Raises:
        ValueError: If there are no frames, a frame is not an RGB image, or ``gap`` is negative.
    """
    if not frames:
        raise ValueError("no frames to stack")
    if gap < 0:
        raise ValueError(f"gap must be >= 0, got {gap}")
    arrays = [np.asarray(frame) for frame in frames]
    for frame in arrays:
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"expected (H, W, 3) uint8 frames, got {frame.shape} {frame.dtype}")
    height = max(frame.shape[0] for frame in arrays)
    width = sum(frame.shape[1] for frame in arrays) + gap * (len(arrays) - 1)
    strip = np.full((height, width, 3), fill, dtype=np.uint8)
    x = 0
    for frame in arrays:
        strip[: frame.shape[0], x : x + frame.shape[1]] = frame
        x += frame.shape[1] + gap
    return strip
