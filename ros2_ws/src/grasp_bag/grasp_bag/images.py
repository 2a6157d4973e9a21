"""Minimal PNG writing (8-bit RGB, no dependencies beyond the standard library and numpy).

Used to save camera frames of an evaluation episode as one strip, frames side by side.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Colour type 2: truecolour (RGB), 8 bits per channel.
_COLOR_TYPE_RGB = 2


def _chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data and the CRC of type and data."""
    crc = zlib.crc32(kind + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def encode_png(rgb: np.ndarray) -> bytes:
    """Encodes an RGB image as PNG bytes.

    Args:
        rgb: Image of shape (H, W, 3), dtype uint8.

    Returns:
        The PNG file's bytes.

    Raises:
        ValueError: If the array is not a non-empty (H, W, 3) uint8 image.
    """
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3 or 0 in rgb.shape:
        raise ValueError(
            f"expected a non-empty (H, W, 3) uint8 image, got shape {rgb.shape} of {rgb.dtype}"
        )
    height, width, _ = rgb.shape
    header = struct.pack(">IIBBBBB", width, height, 8, _COLOR_TYPE_RGB, 0, 0, 0)
    # Every scanline starts with its filter type; 0 (none) keeps the encoder trivial.
    rows = np.zeros((height, 1 + 3 * width), dtype=np.uint8)
    rows[:, 1:] = np.ascontiguousarray(rgb).reshape(height, 3 * width)
    return (
        PNG_SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + _chunk(b"IEND", b"")
    )


def write_png(path: Path | str, rgb: np.ndarray) -> None:
    """Writes an RGB image to a PNG file.

    Args:
        path: File to write (replaced if it exists).
        rgb: Image of shape (H, W, 3), dtype uint8.

    Raises:
        ValueError: If the array is not a non-empty (H, W, 3) uint8 image.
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
