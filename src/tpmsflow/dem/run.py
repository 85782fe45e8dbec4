"""The Python API of the engine: build a scene from arrays, run it, read observables out."""

from __future__ import annotations

import warnings

import numba
import numpy as np

from .. import params
from . import checkpoint
from .constants import (FACES, FLOAT, FREE, FROZEN, INDEX, N_CHUNKS, N_UNITS, NBR, NO_EXIT,
                        STATUS_DONE, STATUS_REBUILD, STATUS_STEP_GUARD)
from .contact import P_YSTAR, Material, pair_coefficients
from .bundles import Box, Entries, Free, Frozen, Work
from .forces import compute_forces, scratch
from .grid import Grid, cell_of, counting_sort, permuted
from .history import remap_history, touch_flags
from .integrate import (advance, final_integrate, first_nonfinite_row, initial_integrate,
                        kick_factors, sleep_pass)
from .lists import build_list, entry_rows, near_cells
from .observe import contact_table, count_inside, hertz_potential, kinetic_energy
from .partition import force_units, layer_units, unit_work, work_cost
from .state import State


class StabilityError(RuntimeError):
    """The stability guard stopped a run: NaN/inf, a particle moving more than half the skin in
    one step, or an overlap above the limit. Carries ``step``, ``particle_id``, ``quantity``,
    ``value`` and ``limit``."""

    def __init__(self, step, time, particle_id, quantity, value, limit, dt):
        self.step, self.time, self.particle_id = step, time, particle_id
        self.quantity, self.value, self.limit, self.dt = quantity, value, limit, dt
        super().__init__(
            f"stability guard at step {step} (t = {time:.6g} s): particle id {particle_id}: "
            f"{quantity} = {value:.6g} exceeds the limit {limit:.6g}. The time step "
            f"dt = {dt:.3g} s is probably too large for this scene (Hertz contacts must be "
            f"resolved by >~10 steps): reduce dt, or check the initial state for overlaps.")


def _row_cap(off):
    """A bound on the next build's row length from the last one (0: none yet, count first)."""
    if off.size < 2 or off[-1] == 0:
        return 0
    return int(1.5 * np.diff(off).max()) + 4


_EMPTY_REC = np.zeros((0, 3), FLOAT)


def _sleep_setting(speed, time, dt):
    """(sleep speed [m s-1], window in steps) of the ``Simulation`` options; (0.0, 0): off."""
    if speed is None and time is None:
        return 0.0, 0
    if speed is None or time is None:
        raise ValueError(f"sleeping needs both sleep_speed [m s-1] and sleep_time [s] "
                         f"(got sleep_speed = {speed!r}, sleep_time = {time!r})")
    speed, time = float(speed), float(time)
    if not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"sleep_speed = {speed!r} m s-1 must be finite and > 0")
    if not (np.isfinite(time) and dt <= time <= 1e6 * dt):
        raise ValueError(f"sleep_time = {time!r} s must be in [dt, 1e6 dt] = [{dt:.3g}, "
                         f"{1e6 * dt:.3g}] s")
    return speed, int(np.ceil(time / dt - 1e-9))


_LAYER_WARNED = []


def _warn_slow_threading_layer():
    """Warn once if Numba runs the parallel kernels on a layer other than OpenMP.

    Measured cost of one parallel region (an empty ``prange``), a time step having three (a
    10k-particle step takes ~300-500 us): OpenMP 0.8-2 us (1 or 2 threads); ``workqueue``
    ~100 us on either (development VM, 2026-12-16); TBB 6-57 us on 2 threads growing over the
    run (2026-12-16), and 0.2, 2.3, then 8.9 ms in three blocks after ``set_num_threads``
    switches (2026-12-19, a Zen 5 VM where Debian's ``liggghts`` package had brought in
    ``libtbb``). The package asks for OpenMP first (``tpmsflow/__init__.py``); Numba falls
    back when the GNU OpenMP runtime (Debian/Ubuntu package ``libgomp1``) is missing, or
    takes the layer the user set in ``NUMBA_THREADING_LAYER``."""
    if _LAYER_WARNED:
        return
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        return
    _LAYER_WARNED.append(layer)
    cost = {"workqueue": "~100 us per parallel region on 1 or 2 threads",
            "tbb": "6 us to 9 ms per parallel region on 2 threads, growing over a run"}
    if layer in cost:
        warnings.warn(f"Numba's threading layer is {layer!r} ({cost[layer]}, measured; OpenMP "
                      "0.8-2 us; a time step has three): install the GNU OpenMP runtime "
                      "(libgomp1) and leave NUMBA_THREADING_LAYER unset (or set it to 'omp') so "
                      "that the 'omp' layer is used", RuntimeWarning, stacklevel=3)


class Simulation:
    """A DEM scene of free spheres and frozen (wall) spheres in an open box.

    Parameters
    ----------
    state : :class:`~tpmsflow.dem.state.State`
    box_lo, box_hi : (3,) [m]; a free particle whose centre leaves [box_lo, box_hi] through
        any face is flagged evacuated at once and removed from the computation at the next
        neighbour rebuild (LIGGGHTS ``boundary f f f``).
    material : :class:`Material` of the free particles (powder-powder contacts)
    wall_material : :class:`Material` of the frozen particles (default: ``material``)
    dt : time step [s] (default ``params.DT``)
    gravity : (3,) [m s-2] (default ``params.GRAVITY`` along -z)
    skin : Verlet skin [m]; default ``params.SKIN_OVER_D`` x the largest diameter
    max_overlap : stability-guard limit on delta / (r_i + r_j) [1] (default
        ``params.MAX_OVERLAP_OVER_D``)
    n_threads : Numba threads (default: Numba's default)
    sleep_speed, sleep_time : sleeping particles, off by default (both None). A free particle
        slower than ``sleep_speed`` [m s-1] (|v| and |w| r) for ``sleep_time`` [s] in a row
        falls asleep: v = w = 0, not integrated, and its contacts with other sleeping or frozen
        particles are not evaluated (their springs kept), until an awake particle hits it
        faster than ``sleep_speed``. The net force must also be at most half the particle's
        weight (``integrate.SLEEP_NET_FORCE``), so a particle in free fall never sleeps (and,
        without gravity, only one with no force on it at all). An approximation (a sleeping
        particle is a wall to an awake slow one): what it costs in accuracy is measured by the
        speed-vs-error study (``results/speed_vs_error.md``; docs/performance.md, "Settled
        questions").
    frame : agitation (docs/model.md §7): a :class:`tpmsflow.frame.Vibration` or
        :class:`~tpmsflow.frame.Rotation` of the cell (anything with ``table(t, g)``), whose
        fictitious forces act on the free particles; the shell stays frozen in the cell frame.
        None (default): gravity alone. Not with sleeping particles.
    """

    def __init__(self, state: State, box_lo, box_hi, material: Material | None = None,
                 wall_material: Material | None = None, dt: float = params.DT,
                 gravity=(0.0, 0.0, -params.GRAVITY), skin: float | None = None,
                 max_overlap: float = params.MAX_OVERLAP_OVER_D, n_threads: int | None = None,
                 sleep_speed: float | None = None, sleep_time: float | None = None,
                 frame=None):
        material = material or Material()
        wall_material = wall_material or material
        if not (np.isfinite(dt) and 0 < dt <= 1e-3):
            raise ValueError(f"dt = {dt!r} s is out of range: must be in (0, 1e-3] s")
        self.lo = np.ascontiguousarray(box_lo, FLOAT).reshape(3)
        self.hi = np.ascontiguousarray(box_hi, FLOAT).reshape(3)
        if not np.all(self.hi > self.lo):
            raise ValueError(f"box_hi {self.hi} must exceed box_lo {self.lo} on every axis [m]")
        dmax = 2.0 * float(state.radius.max()) if state.n else 0.0
        self.skin = params.SKIN_OVER_D * dmax if skin is None else float(skin)
        if not (self.skin > 0):
            raise ValueError(f"skin = {self.skin!r} m must be > 0")
        if not (0 < max_overlap < 1):
            raise ValueError(f"max_overlap = {max_overlap!r} must be in (0, 1) (fraction of d)")
        self.max_overlap_limit = float(max_overlap)
        self.dt = float(dt)
        self.g = np.ascontiguousarray(gravity, FLOAT).reshape(3)
        self.material, self.wall_material = material, wall_material
        self.sleep_speed, self.sleep_steps = _sleep_setting(sleep_speed, sleep_time, self.dt)
        if frame is not None and self.sleep_steps:
            raise ValueError("sleeping particles (sleep_speed, sleep_time) cannot be combined with "
                             "an agitated frame: in a shaken or turning cell nothing is at rest")
        self.frame = frame
        self.pff = pair_coefficients(material, material)
        self.pfw = pair_coefficients(material, wall_material)
        self.n_threads = n_threads
        self._set_threads()

        free = state.kind == FREE
        fr = state.kind == FROZEN
        self.x = state.x[free].copy()
        self.v = state.v[free].copy()
        self.w = state.w[free].copy()
        self.radius = state.radius[free].copy()
        self.mass = state.mass[free].copy()
        self.pid = state.pid[free].copy()
        self.xw = np.ascontiguousarray(state.x[fr])
        self.radw = np.ascontiguousarray(state.radius[fr])
        self.pidw = np.ascontiguousarray(state.pid[fr])
        self.n_initial_free = int(free.sum())
        n = self.n_initial_free
        self.f = np.zeros((n, 3), FLOAT)
        self.t = np.zeros((n, 3), FLOAT)
        self.ovl = np.zeros(n, FLOAT)
        self.exit_step = np.full(n, NO_EXIT, INDEX)
        self.exit_face = np.full(n, -1, np.int8)
        # sleep counters (see integrate.sleep_pass); empty when sleeping is off
        self.quiet = np.zeros(n if self.sleep_steps else 0, np.int32)
        self._chunk_max = np.zeros((N_CHUNKS, 2), FLOAT)
        # removed particles' exit records
        self._gone_pid: list[np.ndarray] = []
        self._gone_step: list[np.ndarray] = []
        self._gone_face: list[np.ndarray] = []

        cutoff = dmax + self.skin
        self.grid = Grid.covering(self.lo, self.hi, cutoff, margin=2 * cutoff,
                                 max_cells=max(4096, 4 * state.n))
        self._ncell = int(np.prod(self.grid.nc))
        # frozen particles are binned once and never moved
        cw = np.empty(self.xw.shape[0], INDEX)
        cell_of(self.xw, self.grid.lo, self.grid.h, self.grid.nc, self.grid.rows, cw)
        orderw, self._startw = counting_sort(cw, np.ones(cw.size, np.bool_), self._ncell)
        self._unitsw = layer_units(self._startw, self.grid.slabs, N_UNITS,
                                   np.arange(self.xw.shape[0] + 1, dtype=INDEX))
        self.xw = np.ascontiguousarray(self.xw[orderw])
        self.radw = np.ascontiguousarray(self.radw[orderw])
        self.pidw = np.ascontiguousarray(self.pidw[orderw])

        self.step = 0
        self.rebuilds = 0
        self.particle_steps = 0
        self.offf = np.zeros(n + 1, INDEX)
        self.nbf = np.zeros(0, NBR)
        self.histf = np.zeros((0, 3), FLOAT)
        self.offw = np.zeros(n + 1, INDEX)
        self.nbw = np.zeros(0, NBR)
        self.histw = np.zeros((0, 3), FLOAT)
        self._recf = self._recw = _EMPTY_REC
        self._rebuild()
        self._forces(record=True)
        _warn_slow_threading_layer()  # after the first parallel kernel has picked the layer
        self._guard()  # refuses an initial state with overlaps above the limit

    # ------------------------------------------------------------------ internals
    def _set_threads(self):
        """Numba's thread count for this run, and one force-kernel scratch slot per thread
        (the kernel deals each phase's units to as many groups as there are slots; the
        result does not depend on it, see ``forces._unit_forces``)."""
        if self.n_threads is not None:
            numba.set_num_threads(int(self.n_threads))
        k = numba.get_num_threads()
        if getattr(self, "_scr", None) is None or self._scr.shape[0] != k:
            self._scr, self._sci = scratch(k)

    @property
    def n_free(self) -> int:
        """Free particles still in the computation."""
        return self.x.shape[0]

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.step * self.dt

    def _raise(self, i, quantity, value, limit):
        raise StabilityError(self.step, self.time, int(self.pid[i]), quantity, float(value),
                             float(limit), self.dt)

    def _guard(self, finite=True, overlap=True):
        """NaN/inf and overlap checks: at the end of every run block; at every rebuild the
        NaN/inf check before binning and the overlap check on the forces computed after it."""
        n = self.n_free
        if n == 0:
            return
        for name, arr in (("position", self.x), ("velocity", self.v),
                          ("angular velocity", self.w)) if finite else ():
            i = first_nonfinite_row(arr)
            if i >= 0:
                self._raise(i, f"non-finite {name}", np.inf, np.finfo(float).max)
        if not overlap:
            return
        i = int(np.argmax(self.ovl))
        if self.ovl[i] > self.max_overlap_limit:
            self._raise(i, "overlap / d", self.ovl[i], self.max_overlap_limit)

    def _step_guard(self):
        step = np.sum((self.dt * self.v) ** 2, axis=1)
        step[~np.isfinite(step)] = np.inf
        i = int(np.argmax(step))
        if not np.isfinite(step[i]):
            self._guard()  # names the non-finite quantity
        self._raise(i, "displacement in one step [m]", np.sqrt(step[i]), 0.5 * self.skin)

    def _rebuild(self):
        # overlaps are checked by the callers on the forces computed after the rebuild (the
        # time loop does not track them, see compute_forces)
        self._guard(overlap=False)
        n = self.n_free
        keep = self.exit_step == NO_EXIT
        if not keep.all():
            gone = ~keep
            self._gone_pid.append(self.pid[gone].copy())
            self._gone_step.append(self.exit_step[gone].copy())
            self._gone_face.append(self.exit_face[gone].copy())
        cells = np.empty(n, INDEX)
        cell_of(self.x, self.grid.lo, self.grid.h, self.grid.nc, self.grid.rows, cells)
        # spatial sort (cell order) + compaction of removed particles in one permutation
        order, start = counting_sort(cells, keep, self._ncell)
        for name in ("x", "v", "w", "radius", "mass", "pid", "exit_step", "exit_face", "f",
                     "t", "ovl") + (("quiet",) if self.sleep_steps else ()):
            setattr(self, name, permuted(order, getattr(self, name)))
        g = self.grid
        # one-scan builds bounded by the last build's longest rows (+ 50 %, + 4)
        offf, nbf = build_list(self.x, self.radius, self.x, self.radius, start, g, self.skin, True,
                               _row_cap(self.offf))
        offw, nbw = build_list(self.x, self.radius, self.xw, self.radw, self._startw, g,
                               self.skin, False, _row_cap(self.offw), self._frozen_near())
        # the work measure counts the contacts at the new positions (see work_cost)
        cost = work_cost(self.x, self.radius, self.xw, self.radw, offf, nbf, offw, nbw)
        self.units = force_units(start, g.slabs, N_UNITS, cost, offf, nbf)
        self.uwork = unit_work(self.units, cost)
        histf = np.empty((nbf.size, 3), FLOAT)
        histw = np.empty((nbw.size, 3), FLOAT)
        remap_history(order, offf, nbf, self.offf, self.nbf, self.histf, True, histf)
        remap_history(order, offw, nbw, self.offw, self.nbw, self.histw, False, histw)
        self.offf, self.nbf, self.histf = offf, nbf, histf
        self.offw, self.nbw, self.histw = offw, nbw, histw
        self._sync_touch()
        self._entry_rows()
        self._kick_factors()
        self.x0 = self.x.copy()
        self.rebuilds += 1

    def _frozen_near(self):
        """The cells with a frozen particle among their 27 (``lists.near_cells``), which
        the free-frozen list build scans; the frozen binning never changes, so computed once
        (also for a simulation loaded from a checkpoint)."""
        if getattr(self, "_nearw", None) is None:
            self._nearw = near_cells(self._startw, self.grid.rows, self.grid.nc)
        return self._nearw

    def _sync_touch(self):
        """The force kernel's contact flags of the list entries, from the springs (see
        ``history.touch_flags``; call it after changing ``histf``/``histw`` from outside)."""
        self.touchf = touch_flags(self.histf)
        self.touchw = touch_flags(self.histw)

    def _kick_factors(self):
        """dt/2m, dt/2I of every free particle; 0 for a sleeping one (its kicks do nothing)."""
        self._hm, self._hr = kick_factors(self.mass, self.radius, self.dt)
        if self.sleep_steps:
            asleep = self.quiet >= self.sleep_steps
            self._hm[asleep] = 0.0
            self._hr[asleep] = 0.0

    @property
    def _quiet(self):
        """The kernels' sleep counters: None when sleeping is off (they compile without it)."""
        return self.quiet if self.sleep_steps else None

    @property
    def _sleep2(self) -> float:
        return float(self.sleep_speed) ** 2 if self.sleep_steps else 0.0

    @property
    def n_asleep(self) -> int:
        """Free particles asleep now (0 when sleeping is off)."""
        return int(np.count_nonzero(self.quiet >= self.sleep_steps)) if self.sleep_steps else 0

    def _entry_rows(self):
        self.rowf = entry_rows(self.offf)
        self.roww = entry_rows(self.offw)

    def _forces(self, record=False, track=True):
        """Forces and torques; ``record`` the contact table, ``track`` the overlaps the guard
        reads (``ovl`` is stale without it)."""
        if record:
            if self._recf.shape[0] != self.nbf.size:
                self._recf = np.zeros((self.nbf.size, 3), FLOAT)
            if self._recw.shape[0] != self.nbw.size:
                self._recw = np.zeros((self.nbw.size, 3), FLOAT)
        g, rot = self.g, None
        if self.frame is not None:  # the cell frame at this step's force time
            row = self._frame_table(self.step, 1)[0]
            g = row[:3]
            if np.any(row[3:] != 0.0):
                rot = np.ascontiguousarray(row[3:])
        ff, fw = self._entries(record)
        compute_forces(self.n_free, self._free(), self._walls(), ff, fw, self._work(), g[0], g[1],
                       g[2], self.dt, record, track, self._quiet, self.sleep_steps, self._sleep2,
                       True, rot)

    # the kernels' grouped arguments (tpmsflow.dem.bundles), from the arrays of this moment (a
    # rebuild replaces them)
    def _free(self) -> Free:
        return Free(self.x, self.v, self.w, self.f, self.t, self.ovl, self.radius, self.mass,
                    self._hm, self._hr, self.x0)

    def _walls(self) -> Frozen:
        return Frozen(self.xw, self.radw)

    def _box(self) -> Box:
        return Box(self.lo, self.hi, self.exit_step, self.exit_face)

    def _entries(self, record: bool) -> tuple[Entries, Entries]:
        """The free-free and free-frozen lists; with ``record`` their contact tables."""
        return (Entries(self.offf, self.nbf, self.rowf, self.histf, self.touchf,
                        self._recf if record else _EMPTY_REC, self.pff),
                Entries(self.offw, self.nbw, self.roww, self.histw, self.touchw,
                        self._recw if record else _EMPTY_REC, self.pfw))

    def _work(self) -> Work:
        return Work(self.units, self.uwork, self._scr, self._sci, self._chunk_max)

    def _frame_table(self, first_step, nsteps):
        """The frame's table (nsteps, 9) at the force times of steps first_step, ... ."""
        t = (first_step + np.arange(nsteps)) * self.dt
        return np.ascontiguousarray(self.frame.table(t, self.g), FLOAT)

    def _finish_step(self, status, record=False):
        """Complete a step stopped after its drift: rebuild (or raise), forces, half kick.

        Overlaps are tracked where the guard reads them, after a rebuild and at the recorded
        last step of a run block, as in the compiled time loop (``advance``)."""
        if status == STATUS_STEP_GUARD:
            self._step_guard()
        if status == STATUS_REBUILD:
            self._rebuild()
        self._forces(record, track=record or status == STATUS_REBUILD)
        if status == STATUS_REBUILD:
            self._guard(finite=False)  # the fresh overlaps; positions were checked by _rebuild
        final_integrate(self.n_free, self.v, self.w, self.f, self.t, self._hm, self._hr)

    def _one_step(self, record):
        self.step += 1
        n = self.n_free
        initial_integrate(n, self.x, self.v, self.w, self.f, self.t, self._hm, self._hr,
                          self.mass, self.x0, self.dt, self.step, self.lo, self.hi,
                          self.exit_step, self.exit_face, self._chunk_max)
        if self.sleep_steps:
            sleep_pass(n, self.v, self.w, self.f, self.t, self._hm, self._hr, self.mass,
                       self.radius, self.dt, self.quiet, self.sleep_steps, self._sleep2, False,
                       self.g[0], self.g[1], self.g[2])
        d2, s2 = self._chunk_max.max(axis=0) if n else (0.0, 0.0)
        guard2 = (0.5 * self.skin) ** 2
        status = (STATUS_STEP_GUARD if s2 > guard2 else
                  STATUS_REBUILD if d2 > guard2 else STATUS_DONE)
        self._finish_step(status, record)
        self.particle_steps += n

    def _advance(self, nsteps):
        """nsteps whole steps; the last one records the contact table."""
        guard2 = (0.5 * self.skin) ** 2
        done = 0
        # the frame's rows of the compiled steps step + 1 ... step + nsteps - 1
        table = None if self.frame is None else self._frame_table(self.step + 1, max(nsteps - 1, 0))
        while done < nsteps - 1:
            n = self.n_free
            ff, fw = self._entries(record=False)
            s, status = advance(nsteps - 1 - done, self.step, n, self._free(), self._box(),
                                self._walls(), ff, fw, self._work(), self.g[0], self.g[1],
                                self.g[2], self.dt, guard2, guard2, self._quiet,
                                self.sleep_steps, self._sleep2,
                                None if table is None else table[done:])
            self.step += s
            done += s
            self.particle_steps += s * n
            if status != STATUS_DONE:
                self._finish_step(status)
        if nsteps > 0:
            self._one_step(record=True)

    # ------------------------------------------------------------------ public API
    def run(self, n_steps: int, callback=None, every: int = 0) -> None:
        """Advance ``n_steps`` steps; call ``callback(self)`` every ``every`` steps (if > 0).

        Raises :class:`StabilityError` (and leaves the run) instead of ever returning a state
        with NaN, a jump of more than half the skin in one step, or an overlap above the limit.
        """
        n_steps = int(n_steps)
        if n_steps < 0:
            raise ValueError(f"n_steps = {n_steps} must be >= 0")
        self._set_threads()
        every = int(every) if every and every > 0 else max(n_steps, 1)
        remaining = n_steps
        while remaining > 0:
            block = min(every, remaining)
            self._advance(block)
            self._guard()
            remaining -= block
            if callback is not None:
                callback(self)

    @property
    def n_inside(self) -> int:
        """Free particles whose centre has never left the box."""
        return int(count_inside(self.n_free, self.exit_step))

    @property
    def n_removed(self) -> int:
        return int(sum(a.size for a in self._gone_pid))

    @property
    def n_evacuated(self) -> int:
        """Removed particles + particles flagged outside but not yet removed."""
        return self.n_removed + self.n_free - self.n_inside

    def kinetic_energy(self) -> float:
        """[J] translational + rotational, free particles still in the computation."""
        return float(kinetic_energy(self.n_free, self.v, self.w, self.radius, self.mass))

    def potential_energy(self) -> float:
        """[J] gravitational (relative to z = 0) + Hertz elastic energy of all contacts."""
        grav = -float(np.sum(self.mass * (self.x @ self.g)))
        el = hertz_potential(self.n_free, self.x, self.radius, self.xw, self.radw, self.offf,
                             self.nbf, self.offw, self.nbw, self.pff[P_YSTAR], self.pfw[P_YSTAR])
        return grav + float(el)

    def max_overlap(self) -> float:
        """Largest overlap [m] over the contacts of the last force evaluation (0 if none)."""
        c = self.contacts()
        return float(c["overlap"].max()) if c["overlap"].size else 0.0

    def snapshot(self) -> dict:
        """Copies of id, position [m] (n, 3), velocity [m s-1] (n, 3) of free particles inside."""
        inside = self.exit_step == NO_EXIT
        return {"id": self.pid[inside].copy(), "position": self.x[inside].copy(),
                "velocity": self.v[inside].copy()}

    def contacts(self) -> dict:
        """Every contact once, as evaluated at the last step of the last ``run`` block."""
        return contact_table(self.n_free, self.pid, self.pidw, self.offf, self.nbf, self.offw,
                             self.nbw, self._recf, self._recw)

    def exits(self) -> dict:
        """Evacuated particles: id, time [s] (end of the step it left in), face (0..5)."""
        inside = self.exit_step == NO_EXIT
        pid = np.concatenate(self._gone_pid + [self.pid[~inside]]).astype(INDEX)
        step = np.concatenate(self._gone_step + [self.exit_step[~inside]])
        face = np.concatenate(self._gone_face + [self.exit_face[~inside]]).astype(np.int8)
        return {"id": pid, "time": step * self.dt, "face": face}

    def exits_per_face(self) -> np.ndarray:
        """(6,) evacuated counts per face, order ``FACES`` = -x, +x, -y, +y, -z, +z."""
        return np.bincount(self.exits()["face"], minlength=len(FACES))[: len(FACES)]

    def by_id(self, ids) -> np.ndarray:
        """Row indices (into ``x``, ``v``, ...) of the free particles with these ids."""
        ids = np.atleast_1d(ids)
        where = {int(p): i for i, p in enumerate(self.pid)}
        return np.array([where[int(p)] for p in ids], dtype=INDEX)

    def save(self, path, extra: dict | None = None):
        """Write the complete engine state (incl. contact histories and exit records) to ``path``
        (``.npz``) atomically; ``extra`` arrays (e.g. sample buffers of the caller) ride along.

        Resuming with :meth:`Simulation.load` continues bitwise identically to an uninterrupted run.
        """
        return checkpoint.save(self, path, extra)

    @classmethod
    def load(cls, path, material=None, wall_material=None, n_threads=None, frame=None):
        """Rebuild a :class:`Simulation` from :meth:`save`; returns (sim, extra dict).

        Raises :class:`~tpmsflow.dem.checkpoint.CheckpointError` for an unreadable file or
        another layout version. ``frame``: the run's agitation (not saved in the checkpoint).
        """
        return checkpoint.load(cls, path, material, wall_material, n_threads, frame)
