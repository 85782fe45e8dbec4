"""Particle dumps that ParaView and OVITO open directly.

Each dump is written twice, atomically: VTK XML unstructured grid of points (``.vtu``: ParaView,
File > Open, then the "Point Gaussian" representation with radius as scale array) and extended
XYZ (``.xyz``: OVITO, File > Load File; also ASE). Point data: ``id``, ``kind`` (the carved
cell's codes: ``tpms.POWDER`` = 0, ``tpms.SHELL`` = 1), ``radius`` [m], ``velocity`` [m s-1],
``force`` magnitude [N] (contacts + gravity).
The shell is written once (``shell.vtu``/``shell.xyz``); powder dumps are
``powder_<step>.vtu``/``.xyz`` with the simulated time in the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import atomic, tpms


def _atomic_write(path: Path, text: str) -> None:
    with atomic.writing(path) as tmp, open(tmp, "w") as fh:
        fh.write(text)


def _vtu(pos, arrays, time):
    n = len(pos)

    def block(a):
        return "\n".join(" ".join(f"{v:.9g}" for v in np.atleast_1d(row)) for row in a)

    data = []
    for name, a in arrays.items():
        a = np.asarray(a)
        ncomp = 1 if a.ndim == 1 else a.shape[1]
        typ = "Int64" if a.dtype.kind in "iu" else "Float64"
        data.append(f'<DataArray type="{typ}" Name="{name}" NumberOfComponents="{ncomp}" '
                    f'format="ascii">\n{block(a)}\n</DataArray>')
    conn = " ".join(map(str, range(n)))
    offs = " ".join(map(str, range(1, n + 1)))
    types = " ".join(["1"] * n)  # VTK_VERTEX
    return f"""<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
<UnstructuredGrid>
<FieldData><DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" format="ascii">{time!r}</DataArray></FieldData>
<Piece NumberOfPoints="{n}" NumberOfCells="{n}">
<PointData Scalars="kind">
{chr(10).join(data)}
</PointData>
<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">
{block(pos)}
</DataArray></Points>
<Cells>
<DataArray type="Int64" Name="connectivity" format="ascii">{conn}</DataArray>
<DataArray type="Int64" Name="offsets" format="ascii">{offs}</DataArray>
<DataArray type="UInt8" Name="types" format="ascii">{types}</DataArray>
</Cells>
</Piece>
</UnstructuredGrid>
</VTKFile>
"""


def _xyz(pos, ids, kind, radius, vel, force, time, box):
    lo, hi = box
    lattice = " ".join(f"{v:.9g}" for v in np.diag(np.asarray(hi) - np.asarray(lo)).ravel())
    origin = " ".join(f"{v:.9g}" for v in lo)
    head = (f'{len(pos)}\nLattice="{lattice}" Origin="{origin}" pbc="F F F" Time={time!r} '
            "Properties=id:I:1:kind:I:1:radius:R:1:pos:R:3:velocity:R:3:force:R:1\n")
    rows = [f"{i} {k} {r:.9g} {p[0]:.9g} {p[1]:.9g} {p[2]:.9g} {v[0]:.9g} {v[1]:.9g} {v[2]:.9g} {f:.9g}"
            for i, k, r, p, v, f in zip(ids, kind, radius, pos, vel, force)]
    return head + "\n".join(rows) + "\n"


def write_dump(folder, stem, ids, kind, radius, position, velocity, force, time, box):
    """Write ``<folder>/<stem>.vtu`` and ``.xyz``. Units: [m], [m s-1], [N], time [s]."""
    folder = Path(folder)
    ids = np.asarray(ids, np.int64)
    kind = np.asarray(kind, np.int64)
    arrays = {"id": ids, "kind": kind, "radius": np.asarray(radius, float),
              "velocity": np.asarray(velocity, float), "force": np.asarray(force, float)}
    _atomic_write(folder / f"{stem}.vtu", _vtu(np.asarray(position, float), arrays, float(time)))
    _atomic_write(folder / f"{stem}.xyz", _xyz(position, ids, kind, arrays["radius"], velocity,
                                             arrays["force"], float(time), box))


def dump_shell(folder, sim, box):
    """The frozen particles, once."""
    z = np.zeros_like(sim.xw)
    write_dump(folder, "shell", sim.pidw, np.full(len(sim.xw), tpms.SHELL, np.int64), sim.radw, sim.xw, z,
               np.zeros(len(sim.xw)), 0.0, box)


def dump_powder(folder, sim, box):
    """The free particles still in the computation, at the current step."""
    force = np.linalg.norm(sim.f, axis=1)
    write_dump(folder, f"powder_{sim.step:09d}", sim.pid, np.full(sim.n_free, tpms.POWDER, np.int64),
               sim.radius, sim.x, sim.v, force, sim.time, box)
