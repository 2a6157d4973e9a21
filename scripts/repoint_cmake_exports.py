"""Repoint the include paths that the ROS 2 wheels' CMake exports carry at this interpreter.

The ``*__rosidl_generator_pyExport.cmake`` files in the wheels name the Python headers and
numpy's include directory of the machine that built them (``/opt/python/cp3XX-cp3XX/...``).
Building an interface package against them fails until they name this venv's own. Idempotent.
"""

import re
import sys
import sysconfig
from pathlib import Path

import numpy


def repoint(prefix: Path) -> int:
    """Rewrite every generator export under ``prefix/share``; return how many files changed."""
    python_include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    line = re.compile(r'(INTERFACE_INCLUDE_DIRECTORIES\s+")([^"]*)(")')
    changed = 0
    for export in sorted(prefix.glob("share/*/cmake/*__rosidl_generator_pyExport.cmake")):
        text = export.read_text()

        def fix(match: re.Match) -> str:
            dirs = []
            for entry in match.group(2).split(";"):
                if re.search(r"/include/python3\.\d+$", entry):
                    entry = python_include
                elif re.search(r"numpy/(_core|core)/include$", entry):
                    entry = numpy_include
                dirs.append(entry)
            return match.group(1) + ";".join(dirs) + match.group(3)

        new = line.sub(fix, text)
        if new != text:
            export.write_text(new)
            changed += 1
    return changed


if __name__ == "__main__":
    count = repoint(Path(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
    print(f"[setup] repointed {count} CMake export(s)", file=sys.stderr)
