"""Coarse tetrahedral meshes made in code, for PyBullet's Neo-Hookean soft bodies.

The PyBullet wheel ships no tetrahedral (``.vtk``) meshes, and a body's FEM behaviour depends on
its mesh, so the reference bodies are generated here: deterministic, small and testable.

A cube lattice of ``cells`` cells per edge is split into tetrahedra by the Kuhn (Freudenthal)
subdivision: every cell into six tetrahedra that share its main diagonal. Neighbouring cells then
agree on the diagonals of their shared faces, so the mesh is conforming (no hanging edges). A
ball is the same lattice mapped radially, each node ``p`` of the cube ``[-r, r]^3`` moved to
``p * |p|_inf / |p|_2``: the cube's concentric shells become concentric spheres, and the map is
continuous and one-to-one, so no tetrahedron turns inside out.

Meshes are written as legacy ASCII VTK (``DATASET UNSTRUCTURED_GRID``, cell type 10), the format
PyBullet's ``loadSoftBody`` reads. Coordinates are in metres in the body's own frame.

The writer is this module's own, not meshio's, for a measured reason: PyBullet's reader wants
each cell on one line (``4 a b c d``), and meshio 5.3.5 writes legacy VTK (``fmt_version="4.2"``,
ASCII) with one number per line, which PyBullet 3.2.7 refuses ("Only Tetrahedra are supported in
VTK file"). The tests read what this writes back with meshio, an independent reader.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

VTK_TETRA = 10
"""VTK cell type of a linear tetrahedron."""

# A cell's corners indexed by their bits (x + 2y + 4z); each permutation of the axes gives one
# path from corner 0 to corner 7 along the edges, and each path is one tetrahedron.
_KUHN_TETS = np.array(
    [[0, 1 << a, (1 << a) | (1 << b), 7] for a, b, _ in itertools.permutations(range(3))]
)


@dataclass(frozen=True)
class TetMesh:
    """A tetrahedral mesh.

    Attributes:
        nodes: Node positions (N, 3) in metres.
        tets: Node indices (M, 4) of each tetrahedron, ordered so that its signed volume is
            positive.
    """

    nodes: np.ndarray
    tets: np.ndarray

    def volumes(self) -> np.ndarray:
        """Signed volumes (M,) in cubic metres; positive for every well-formed tetrahedron."""
        a, b, c, d = (self.nodes[self.tets[:, i]] for i in range(4))
        return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6.0

    def boundary_faces(self) -> np.ndarray:
        """Triangles (F, 3) that belong to one tetrahedron only: the mesh's surface."""
        faces = np.concatenate(
            [
                self.tets[:, [1, 2, 3]],
                self.tets[:, [0, 3, 2]],
                self.tets[:, [0, 1, 3]],
                self.tets[:, [0, 2, 1]],
            ]
        )
        keys = np.sort(faces, axis=1)
        _, index, counts = np.unique(keys, axis=0, return_index=True, return_counts=True)
        return faces[index[counts == 1]]

    def surface_nodes(self) -> np.ndarray:
        """Indices of the nodes on the surface, sorted."""
        return np.unique(self.boundary_faces())

    def to_vtk(self) -> str:
        """The mesh as legacy ASCII VTK text."""
        lines = [
            "# vtk DataFile Version 2.0",
            "grasp_sim tetrahedral mesh",
            "ASCII",
            "DATASET UNSTRUCTURED_GRID",
            f"POINTS {len(self.nodes)} double",
        ]
        lines += [" ".join(f"{v:.9g}" for v in node) for node in self.nodes]
        lines.append(f"CELLS {len(self.tets)} {5 * len(self.tets)}")
        lines += ["4 " + " ".join(str(int(i)) for i in tet) for tet in self.tets]
        lines.append(f"CELL_TYPES {len(self.tets)}")
        lines += [str(VTK_TETRA)] * len(self.tets)
        return "\n".join(lines) + "\n"

    def write_vtk(self, path: str | Path) -> Path:
        """Writes the mesh as legacy ASCII VTK and returns the path."""
        path = Path(path)
        path.write_text(self.to_vtk())
        return path


def cube(size: float, cells: int) -> TetMesh:
    """A cube of edge ``size`` metres centred on the origin, ``cells`` lattice cells per edge.

    Raises:
        ValueError: If ``size`` is not positive or ``cells`` is below 1.
    """
    if size <= 0.0 or cells < 1:
        raise ValueError(f"size must be > 0 and cells >= 1, got {size} and {cells}")
    n = cells + 1
    ticks = np.linspace(-size / 2.0, size / 2.0, n)
    # Index order x fastest, matching the corner bits (x + 2y + 4z) of _KUHN_TETS.
    z, y, x = np.meshgrid(ticks, ticks, ticks, indexing="ij")
    nodes = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    i, j, k = np.meshgrid(np.arange(cells), np.arange(cells), np.arange(cells), indexing="ij")
    origin = (i + n * j + n * n * k).ravel()
    corner_offsets = np.array([(b & 1) + n * ((b >> 1) & 1) + n * n * (b >> 2) for b in range(8)])
    tets = (origin[:, None, None] + corner_offsets[_KUHN_TETS][None]).reshape(-1, 4)
    return _oriented(TetMesh(nodes, tets))


def sphere(radius: float, cells: int) -> TetMesh:
    """A ball of ``radius`` metres centred on the origin: :func:`cube` mapped radially.

    Args:
        radius: Radius in metres.
        cells: Lattice cells per edge of the cube that is mapped (2 or more: one cell would map
            every node onto the surface).

    Raises:
        ValueError: If ``radius`` is not positive or ``cells`` is below 2.
    """
    if radius <= 0.0 or cells < 2:
        raise ValueError(f"radius must be > 0 and cells >= 2, got {radius} and {cells}")
    mesh = cube(2.0 * radius, cells)
    nodes = mesh.nodes.copy()
    inf_norm = np.abs(nodes).max(axis=1)
    two_norm = np.linalg.norm(nodes, axis=1)
    moved = two_norm > 0.0
    nodes[moved] *= (inf_norm[moved] / two_norm[moved])[:, None]
    return _oriented(TetMesh(nodes, mesh.tets))


def _oriented(mesh: TetMesh) -> TetMesh:
    """Swaps two nodes of every negatively oriented tetrahedron."""
    tets = mesh.tets.copy()
    negative = mesh.volumes() < 0.0
    tets[negative, 2], tets[negative, 3] = mesh.tets[negative, 3], mesh.tets[negative, 2]
    return TetMesh(mesh.nodes, tets)
