"""Checkpoints of a :class:`~tpmsflow.dem.run.Simulation`: the complete engine state in one
``.npz`` file (:func:`save`) and a Simulation rebuilt from it (:func:`load`), what
``Simulation.save`` and ``Simulation.load`` call; the layout (:data:`CHECKPOINT_LAYOUT`) and
:class:`CheckpointError`.
"""

from __future__ import annotations

import numpy as np

from .constants import FLOAT, INDEX, N_CHUNKS
from .grid import Grid
from .partition import unit_work, work_cost

#: version of the checkpoint layout; bump whenever the arrays saved by ``Simulation.save`` change
#: (3: the free-free half list's pairs under the later particle, ``lists.scan_neighbors``,
#: the blocked cell order and the sleep counters). Only this layout is read.
CHECKPOINT_LAYOUT = 3
_CKPT_ARRAYS = ("x", "v", "w", "radius", "mass", "pid", "exit_step", "exit_face", "f", "t",
                "ovl", "x0", "offf", "nbf", "histf", "offw", "nbw", "histw", "units", "_recf",
                "_recw",
                "xw", "radw", "pidw", "_startw", "lo", "hi", "g", "pff", "pfw")
_CKPT_SCALARS = ("step", "rebuilds", "particle_steps", "n_initial_free", "dt", "skin",
                 "max_overlap_limit")
#: the sleep setting and counters (empty counters when sleeping is off)
_CKPT_SLEEP = ("quiet", "sleep_speed", "sleep_steps")


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed: corrupted, foreign layout, or another scene."""


def save(sim, path, extra: dict | None = None):
    """Write the complete engine state of the :class:`~tpmsflow.dem.run.Simulation` ``sim``
    (incl. contact histories and exit records) to ``path`` (``.npz``) atomically; ``extra``
    arrays ride along (``Simulation.save``). Returns ``path``."""
    from pathlib import Path

    from .. import atomic

    path = Path(path)
    data = {f"a_{k}": getattr(sim, k) for k in _CKPT_ARRAYS}
    data.update({f"s_{k}": np.asarray(getattr(sim, k)) for k in _CKPT_SCALARS})
    data["gone_pid"] = np.concatenate(sim._gone_pid) if sim._gone_pid else np.zeros(0, INDEX)
    data["gone_step"] = np.concatenate(sim._gone_step) if sim._gone_step else np.zeros(0, INDEX)
    data["gone_face"] = np.concatenate(sim._gone_face) if sim._gone_face else np.zeros(0, np.int8)
    data["grid"] = np.concatenate([sim.grid.lo, [sim.grid.h], sim.grid.nc.astype(FLOAT)])
    # the cell order the frozen particles (_startw) and the units were binned in
    data["grid_rows"], data["grid_slabs"] = sim.grid.rows, sim.grid.slabs
    data["layout"] = np.asarray(CHECKPOINT_LAYOUT)
    for k in _CKPT_SLEEP:
        data[f"o_{k}"] = np.asarray(getattr(sim, k))
    for k, v in (extra or {}).items():
        data[f"x_{k}"] = np.asarray(v)
    # a temporary file with the umask's mode, flushed, renamed: the previous checkpoint stays
    # until this one is complete (tpmsflow.atomic)
    with atomic.writing(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **data)
    return path


def load(cls, path, material=None, wall_material=None, n_threads=None, frame=None):
    """A :class:`~tpmsflow.dem.run.Simulation` (of class ``cls``) rebuilt from :func:`save`,
    and the extra arrays: (sim, extra dict) (``Simulation.load``). Raises
    :class:`CheckpointError` for an unreadable file or another layout version."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as exc:  # zipfile/OSError/ValueError: a truncated or foreign file
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc
    layout = int(data.get("layout", -1))
    if layout != CHECKPOINT_LAYOUT:
        raise CheckpointError(f"checkpoint {path} has layout {layout}, this engine reads "
                              f"only layout {CHECKPOINT_LAYOUT}: refusing to load it")
    sim = cls.__new__(cls)
    try:
        for k in _CKPT_ARRAYS:
            setattr(sim, k, np.ascontiguousarray(data[f"a_{k}"]))
        for k in _CKPT_SCALARS:
            setattr(sim, k, data[f"s_{k}"].item())
        g = data["grid"]
        rows, slabs = data["grid_rows"].astype(INDEX), data["grid_slabs"].astype(INDEX)
        sim.grid = Grid(lo=g[:3].copy(), h=float(g[3]), nc=g[4:7].astype(INDEX), rows=rows,
                        slabs=slabs)
        sim.sleep_speed = float(data["o_sleep_speed"])
        sim.sleep_steps = int(data["o_sleep_steps"])
        sim.quiet = np.ascontiguousarray(data["o_quiet"], np.int32)
    except KeyError as exc:
        raise CheckpointError(f"checkpoint {path} lacks {exc}") from exc
    sim._ncell = int(np.prod(sim.grid.nc))
    sim._gone_pid = [data["gone_pid"]]
    sim._gone_step = [data["gone_step"]]
    sim._gone_face = [data["gone_face"]]
    sim._chunk_max = np.zeros((N_CHUNKS, 2), FLOAT)
    sim._entry_rows()
    sim._kick_factors()
    sim._sync_touch()
    # the units' work only deals them to the threads (no effect on the results): measured
    # again on the loaded positions rather than saved
    sim.uwork = unit_work(sim.units, work_cost(sim.x, sim.radius, sim.xw, sim.radw, sim.offf,
                                               sim.nbf, sim.offw, sim.nbw))
    sim.material = material
    sim.wall_material = wall_material
    sim.n_threads = n_threads
    sim.frame = frame  # not saved: the caller passes the run's agitation again
    sim._set_threads()
    extra = {k[2:]: v for k, v in data.items() if k.startswith("x_")}
    return sim, extra
