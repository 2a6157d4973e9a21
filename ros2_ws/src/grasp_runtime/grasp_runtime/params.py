"""Parameters of the grasp nodes: defaults, descriptions and ranges from ``config/*.yaml``.

The YAML files are the one place a parameter is written down. They use the ``ros__parameters``
layout, so the same file also works with ``--params-file``. The comment block right above a
parameter is its description (``ros2 param describe`` shows it); a parameter without a comment
of its own shares the description of the one before it (a group under one comment). A comment
line ``range: LOW..HIGH`` (inclusive; either side may be left empty) is the parameter's allowed
range instead, enforced by rclpy when the parameter is declared or set::

    # Seconds to wait for the environments' services at start-up.
    # range: 0.0..
    connect_timeout: 30.0
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

_PARAMETER_LINE = re.compile(r"^    ([A-Za-z_][A-Za-z0-9_]*):")
_RANGE_LINE = re.compile(r"^range:\s*(\S*)\s*\.\.\s*(\S*)\s*$")


def config_path(package: str, filename: str) -> Path:
    """Locate ``config/<filename>`` of ``package``: installed share directory, else source tree."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        installed = Path(get_package_share_directory(package)) / "config" / filename
        if installed.is_file():
            return installed
    except (ImportError, PackageNotFoundError):
        pass
    # From the source tree (unit tests): src/grasp_interface/grasp_interface/params.py -> src/.
    source = Path(__file__).resolve().parents[2] / package / "config" / filename
    if source.is_file():
        return source
    raise FileNotFoundError(f"no config/{filename} in package {package}")


def load_defaults(package: str, filename: str) -> dict[str, Any]:
    """Return the ``/**: ros__parameters`` mapping of a package's parameter file."""
    return read_defaults(config_path(package, filename))


def read_defaults(path: Path) -> dict[str, Any]:
    """Return the ``/**: ros__parameters`` mapping of a parameter file."""
    with path.open() as stream:
        document = yaml.safe_load(stream) or {}
    try:
        return dict(document["/**"]["ros__parameters"])
    except (KeyError, TypeError):
        raise ValueError(f"{path}: expected a '/**: ros__parameters:' mapping") from None


@dataclass(frozen=True)
class ParameterInfo:
    """One parameter of a node, as its YAML file describes it.

    Attributes:
        name: Parameter name.
        default: Default value.
        description: The comment above it, joined into one paragraph.
        low: Smallest allowed value, or ``None``.
        high: Largest allowed value, or ``None``.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None

    def descriptor(self, read_only: bool = False, dynamic_typing: bool = False):
        """The ``ParameterDescriptor`` to declare this parameter with.

        A range applies to numeric parameters only: an integer range for an ``int`` default,
        a floating-point one otherwise.
        """
        descriptor = ParameterDescriptor(
            description=self.description, read_only=read_only, dynamic_typing=dynamic_typing
        )
        if self.low is None and self.high is None:
            return descriptor
        if isinstance(self.default, bool) or not isinstance(self.default, int | float):
            raise ValueError(f"parameter {self.name}: a range needs a numeric default")
        if isinstance(self.default, int) and not dynamic_typing:
            low = -(2**63) if self.low is None else int(self.low)
            high = 2**63 - 1 if self.high is None else int(self.high)
            descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=0)]
        else:
            low = -sys.float_info.max if self.low is None else float(self.low)
            high = sys.float_info.max if self.high is None else float(self.high)
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=low, to_value=high, step=0.0)
            ]
        return descriptor


def load_parameters(package: str, filename: str) -> dict[str, ParameterInfo]:
    """Every parameter of a package's parameter file with its default, description and range.

    Raises:
        ValueError: If the file is not a ``/**: ros__parameters`` mapping, or a ``range:`` line
            is malformed.
    """
    return read_parameters(config_path(package, filename))


def read_parameters(path: Path) -> dict[str, ParameterInfo]:
    """Every parameter of a parameter file, as :func:`load_parameters` describes them."""
    defaults = read_defaults(path)
    described: dict[str, ParameterInfo] = {}
    comment: list[str] = []
    previous = ""
    bounds: tuple[float | None, float | None] = (None, None)
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("#") and line.startswith("    #"):
            text = stripped.lstrip("#").strip()
            match = _RANGE_LINE.match(text)
            if match:
                bounds = (_bound(match[1], path, number), _bound(match[2], path, number))
            elif text:
                comment.append(text)
            continue
        match = _PARAMETER_LINE.match(line)
        if match and match[1] in defaults:
            name = match[1]
            description = " ".join(comment) if comment else previous
            described[name] = ParameterInfo(name, defaults[name], description, *bounds)
            previous, comment, bounds = description, [], (None, None)
    missing = sorted(set(defaults) - set(described))
    if missing:
        raise ValueError(f"{path}: parameters not at the top level of ros__parameters: {missing}")
    return described


def _bound(text: str, path: Path, line: int) -> float | None:
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{path}:{line}: range bound {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{path}:{line}: range bound {text!r} is not finite")
    return value


def declare_parameters(node, package: str, filename: str, read_only: bool = False) -> None:
    """Declare every parameter of a package's parameter file on ``node``, described.

    Raises:
        rclpy.exceptions.InvalidParameterValueException: An override lies outside a range.
    """
    for info in load_parameters(package, filename).values():
        node.declare_parameter(info.name, info.default, info.descriptor(read_only=read_only))
