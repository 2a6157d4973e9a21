"""Parameter defaults of the grasp nodes, read from each package's ``config/*.yaml``.

The YAML files are the one place a default is written. They use the ``ros__parameters`` layout,
so the same file also works with ``--params-file``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def config_path(package: str, filename: str) -> Path:
    """Locate ``config/<filename>`` of ``package``: installed share directory, else source tree."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        installed = Path(get_package_share_directory(package)) / "config" / filename
        if installed.is_file():
            return installed
    except (ImportError, PackageNotFoundError):
        pass
    # Running from the source tree (unit tests): src/grasp_sim/grasp_sim/params.py -> src/.
    source = Path(__file__).resolve().parents[2] / package / "config" / filename
    if source.is_file():
        return source
    raise FileNotFoundError(f"no config/{filename} in package {package}")


def load_defaults(package: str, filename: str) -> dict[str, Any]:
    """Return the ``/**: ros__parameters`` mapping of a package's parameter file."""
    path = config_path(package, filename)
    with path.open() as stream:
        document = yaml.safe_load(stream) or {}
    try:
        return dict(document["/**"]["ros__parameters"])
    except (KeyError, TypeError):
        raise ValueError(f"{path}: expected a '/**: ros__parameters:' mapping") from None
