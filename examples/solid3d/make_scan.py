"""Write potato_scan.stl: a closed surface mesh standing for a 3-D scan of a potato.

A scanner's pipeline hands over a triangulated surface in millimetres with z up; this one is a
unit sphere's surface mesh (gmsh) stretched to 90 x 60 x 55 mm and bumped radially by a few
smooth random lobes (seeded), written as binary STL. The scenario potato_scan.toml reads it
with scale = 0.001 and up = "z".

    python examples/solid3d/make_scan.py      # rewrites examples/solid3d/potato_scan.stl
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
AXES_MM = np.array([45.0, 30.0, 27.5])  # semi-axes (mm): x, y, z (z up, as the scanner writes)
EDGE = 0.16  # surface edge on the unit sphere


def sphere_surface(edge: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and outward triangles of gmsh's surface mesh of the unit sphere."""
    import gmsh

    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addSphere(0, 0, 0, 1.0)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", edge)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, _, conn = gmsh.model.mesh.getElements(2)
        index = np.zeros(int(tags.max()) + 1, int)
        index[tags] = np.arange(len(tags))
        pts = coords.reshape(-1, 3)
        tris = index[np.asarray(conn[0], int).reshape(-1, 3)]
    finally:
        gmsh.finalize()
    p = pts[tris]
    inward = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p.mean(axis=1)) < 0
    tris[inward] = tris[inward][:, [0, 2, 1]]
    return pts, tris


def main() -> Path:
    rng = np.random.default_rng(np.random.SeedSequence(2026))
    pts, tris = sphere_surface(EDGE)
    n = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    lobes = rng.normal(size=(6, 3))
    lobes /= np.linalg.norm(lobes, axis=1, keepdims=True)
    bump = 1.0 + 0.06 * np.exp(-((1 - n @ lobes.T) / 0.25)).sum(axis=1)
    points = n * bump[:, None] * AXES_MM
    points[:, 2] -= points[:, 2].min()  # resting near z = 0 of the scanner's frame

    import meshio

    out = HERE / "potato_scan.stl"
    meshio.write(out, meshio.Mesh(points, [("triangle", tris)]), file_format="stl", binary=True)
    return out


if __name__ == "__main__":
    print(f"wrote {main()}")
