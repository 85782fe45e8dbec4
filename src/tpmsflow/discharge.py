"""One discharge run: a carved cell drains under gravity; retention, kinematics and contacts sampled.

:func:`run_discharge` takes a carved cell (``tpmsflow.tpms`` NetCDF layout, docs/interfaces.md)
and the resolved SI settings of :func:`tpmsflow.config.run_settings`, drives the DEM engine
(``tpmsflow.dem``) from event to event (retention samples and snapshot instants), and returns one
self-describing Dataset:

- per sample (``time`` [s] with ``t_star``): retention, powder inside/evacuated, cumulative exits
  per face, kinetic energy, largest overlap, and the ``arrested`` flag;
- per snapshot (``snapshot`` = requested t*): the mid-plane slab |y| < d/2 of free particles (x, z,
  v_z, padded with NaN), and fixed-bin histograms (counts) of δ/d and |F|/F_g over all contacts.

Early stop (on by default): when the cell is empty, or no particle has left for a window of
``early_stop_window_t_star`` while the kinetic energy per particle inside is below
``early_stop_ke_ratio`` · m g d, the remaining samples and snapshots are filled with the final
state and flagged, so every run has the same time axis.
"""

from __future__ import annotations

import json
import math
import os
import time as _time
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from . import __version__, io, params, tpms, variables
from .config import RunSettings

#: cube faces in the engine's order (``Simulation.exits_per_face``)
FACES = params.FACES


def _fmt_hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--:--"
    s = int(round(seconds))
    return f"{s // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


@dataclass
class _Recorder:
    """Sample and snapshot buffers, filled as the run advances."""

    n_samples: int
    n_snapshots: int
    rows: dict = field(default_factory=dict)

    def __post_init__(self):
        n = self.n_samples
        self.n_inside = np.zeros(n, np.int64)
        self.n_evacuated = np.zeros(n, np.int64)
        self.exits = np.zeros((n, len(FACES)), np.int64)
        self.kinetic_energy = np.zeros(n)
        self.max_overlap = np.full(n, np.nan)
        self.arrested = np.zeros(n, np.int8)
        self.elapsed_wall_time = np.full(n, np.nan)
        self.cumulative_particle_steps = np.zeros(n, np.int64)
        self.snap_time = np.full(self.n_snapshots, np.nan)
        self.snap_arrested = np.zeros(self.n_snapshots, np.int8)
        self.slabs: list = [None] * self.n_snapshots
        self.hists: list = [None] * self.n_snapshots


def _slab(sim, d: float):
    snap = sim.snapshot()
    pos = np.asarray(snap["position"], float).reshape(-1, 3)
    vel = np.asarray(snap["velocity"], float).reshape(-1, 3)
    sel = np.abs(pos[:, 1]) < 0.5 * d
    return pos[sel, 0], pos[sel, 2], vel[sel, 2]


def _histograms(sim, settings: RunSettings, d: float, weight: float):
    # the engine records the contacts of the last step of every run() block, set-up included
    c = sim.contacts()
    overlap = np.asarray(c["overlap"], float)
    force = np.asarray(c["total_force"], float)  # |F_n + F_t| >= 0
    o_edges = np.linspace(0.0, settings.overlap_max_over_d, settings.overlap_bins + 1)
    f_edges = np.linspace(0.0, settings.force_max_over_weight, settings.force_bins + 1)
    o, f = overlap / d, force / weight
    o_hist = np.histogram(o, bins=o_edges)[0]
    f_hist = np.histogram(f, bins=f_edges)[0]
    return {
        "overlap_hist": o_hist.astype(np.int64),
        "force_hist": f_hist.astype(np.int64),
        "overlap_overflow": int(np.count_nonzero(o > o_edges[-1])),
        "force_overflow": int(np.count_nonzero(f > f_edges[-1])),
        "n_contacts": int(overlap.size),
        "o_edges": o_edges,
        "f_edges": f_edges,
    }


class Interrupted(SystemExit):
    """Raised after SIGTERM or SIGINT (Ctrl-C) once the checkpoint is written (exit status 128 +
    the signal's number: 143 for SIGTERM, 130 for SIGINT, as if the signal had ended the process)."""

    def __init__(self, path, signum=15):
        import signal

        super().__init__(128 + int(signum))
        self.path = path
        self.signal_name = signal.Signals(signum).name

    def __str__(self):
        return f"{self.signal_name}: checkpoint written to {self.path}; run the job again to resume"


def remaining_particle_steps(n_free: float, outflow_per_step: float, steps_left: float) -> float:
    """Particle-steps still to come when ``n_free`` particles are in and leave at
    ``outflow_per_step`` (>= 0) for ``steps_left`` steps: linearly to empty, none after."""
    n, r, S = max(float(n_free), 0.0), max(float(outflow_per_step), 0.0), max(float(steps_left), 0.0)
    if r <= 0.0 or n / r >= S:
        return n * S - 0.5 * r * S * S
    return 0.5 * n * (n / r)


class EtaEstimator:
    """Remaining wall time of a discharge from the work actually left, not from a constant cost
    per step: a step costs about as much as the free particles it moves, and they leave.

    From the last ``window`` progress points: the recent cost [s] per particle-step, and the recent
    outflow [particles per step], with which the free particles are projected linearly to empty
    (:func:`remaining_particle_steps`). An early stop (arrest) ends a run sooner than this says.
    """

    def __init__(self, window: int = 4):
        from collections import deque

        self.points = deque(maxlen=window + 1)

    def update(self, wall: float, particle_steps: int, step: int, n_free: int) -> None:
        self.points.append((float(wall), int(particle_steps), int(step), int(n_free)))

    def estimate(self, n_total: int):
        """(seconds left, particle-steps left, seconds per particle-step); NaN where unknown."""
        nan = float("nan")
        if len(self.points) < 2:
            return nan, nan, nan
        (w0, p0, s0, n0), (w1, p1, s1, n1) = self.points[0], self.points[-1]
        if s1 <= s0:
            return nan, nan, nan
        if n1 == 0:
            return 0.0, 0.0, nan
        if p1 <= p0:
            return nan, nan, nan
        cost = (w1 - w0) / (p1 - p0)
        work = remaining_particle_steps(n1, (n0 - n1) / (s1 - s0), n_total - s1)
        return cost * work, work, cost


def _run_key(cell: xr.Dataset, settings: RunSettings, k_c: float) -> str:
    """Identity of a run: the cell's particles, the settings and k_c (a checkpoint of any other
    run is refused)."""
    import hashlib

    h = hashlib.sha256()
    h.update(json.dumps(settings.job_params(), sort_keys=True).encode())
    h.update(repr(float(k_c)).encode())
    for name in ("position", "radius", "kind"):
        h.update(np.ascontiguousarray(cell[name].values).tobytes())
    return h.hexdigest()


class _Checkpointer:
    """Periodic and SIGTERM checkpoints of one discharge run (see :func:`run_discharge`)."""

    _REC_ARRAYS = ("n_inside", "n_evacuated", "exits", "kinetic_energy", "max_overlap",
                   "arrested", "elapsed_wall_time", "cumulative_particle_steps", "snap_time",
                   "snap_arrested")

    def __init__(self, path, interval, key, log, threads=None):
        from pathlib import Path

        self.threads = threads
        self.path = Path(path) if path else None
        self.interval, self.key, self.log = float(interval), key, log
        self.last = _time.perf_counter()
        self.term = None  # the signal number once SIGTERM or SIGINT arrived
        self.written_by = None  # the code revision of the checkpoint resumed from

    # -- SIGTERM, SIGINT ---------------------------------------------------------------------
    def sigterm_guard(self):
        """While the run goes, SIGTERM (a scheduler's stop, ``scancel``) and SIGINT (Ctrl-C) both
        ask for a checkpoint at the next callback, then :class:`Interrupted`; a second SIGINT
        while waiting for it interrupts at once (KeyboardInterrupt; the last periodic checkpoint
        stays, as every write is atomic)."""
        import contextlib
        import signal
        import threading

        if self.path is None or threading.current_thread() is not threading.main_thread():
            return contextlib.nullcontext()

        @contextlib.contextmanager
        def guard():
            def handler(signum, frame):
                if self.term is not None and signum == signal.SIGINT:
                    raise KeyboardInterrupt
                self.term = signum  # acted on at the next callback, at a consistent state

            old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
            try:
                yield
            finally:
                for s, h in old.items():
                    signal.signal(s, h)

        return guard()

    # -- save / load -------------------------------------------------------------------------
    def maybe_save(self, sim, rec, loop, wall0):
        if self.path is None:
            return
        import signal

        from .atomic import WriteError

        now = _time.perf_counter()
        if self.term is not None or now - self.last >= self.interval:
            try:
                self.save(sim, rec, loop, wall0)
            except WriteError as exc:  # a full disk: the previous checkpoint is intact
                if self.term is not None:
                    raise
                self.log(f"checkpoint not written ({exc}); the run goes on")
            self.last = now
            if self.term is not None:
                name = signal.Signals(self.term).name
                self.log(f"{name} received: checkpoint written to {self.path} at step {sim.step}; "
                         f"run the job again to resume")
                raise Interrupted(self.path, self.term)

    def save(self, sim, rec, loop, wall0):
        extra = {"run_key": np.asarray(self.key), "git_revision": np.asarray(io.git_revision())}
        for name in self._REC_ARRAYS:
            extra[f"rec_{name}"] = getattr(rec, name)
        extra["loop"] = np.array([loop["k"], loop["last_exit_step"], loop["last_evacuated"]], np.int64)
        extra["wall_before"] = np.asarray(loop["wall_before"] + _time.perf_counter() - wall0)
        done = np.array([s is not None for s in rec.slabs], bool)
        extra["snap_done"] = done
        for j in np.nonzero(done)[0]:
            x, z, vz = rec.slabs[j]
            extra[f"slab{j}"] = np.stack([x, z, vz])
            for k, v in rec.hists[j].items():
                extra[f"hist{j}_{k}"] = np.asarray(v)
        sim.save(self.path, extra=extra)

    def resume(self, engine, rec, loop):
        """Load the checkpoint into ``rec``/``loop``; return the engine Simulation or None."""
        if self.path is None:
            return None
        from .atomic import leftovers

        stale = leftovers(self.path)  # a save killed mid-way (kill -9): never read, removed
        for tmp in stale:
            tmp.unlink(missing_ok=True)
        if stale:
            self.log(f"removed {len(stale)} temporary file(s) of an unfinished checkpoint write "
                     f"beside {self.path}")
        if not self.path.exists():
            return None
        if engine is None:
            from . import dem as engine
        try:
            sim, extra = engine.Simulation.load(self.path, n_threads=self.threads)
            if str(extra.get("run_key", "")) != self.key:
                raise engine.CheckpointError("it belongs to another run (cell, settings or k_c differ)")
            written_by = str(extra.get("git_revision", "unknown"))
            for name in self._REC_ARRAYS:
                getattr(rec, name)[...] = extra[f"rec_{name}"]
            k, les, lev = (int(v) for v in extra["loop"])
            for j in np.nonzero(extra["snap_done"])[0]:
                x, z, vz = extra[f"slab{j}"]
                rec.slabs[j] = (x, z, vz)
                pre = f"hist{j}_"
                rec.hists[j] = {key[len(pre):]: (v.item() if v.ndim == 0 else v)
                                for key, v in extra.items() if key.startswith(pre)}
        except (engine.CheckpointError, KeyError, ValueError) as exc:
            kept = self.set_aside()
            self.log(f"refusing checkpoint {self.path}: {exc}; kept as {kept}; starting over")
            return None
        loop.update(k=k, last_exit_step=les, last_evacuated=lev,
                    wall_before=float(extra["wall_before"]))
        self.log(f"resumed from checkpoint {self.path} at step {sim.step} (t = {sim.time:.6g} s)")
        here = io.git_revision()
        if written_by != here:
            # same layout, cell, settings and k_c: resumed; the run file records both revisions
            self.log(f"note: the checkpoint was written by code revision {written_by}, this is {here}")
        self.written_by = written_by
        return sim

    def set_aside(self):
        """Move a refused checkpoint to ``<name>.refused`` (replacing an older one there): it is
        not loaded again, and not lost if it was refused by mistake (a config changed and back)."""
        kept = self.path.with_name(self.path.name + ".refused")
        os.replace(self.path, kept)
        return kept

    def remove(self):
        if self.path is not None:
            self.path.unlink(missing_ok=True)


def early_stop_reason(n_inside: int, steps_since_exit: int, kinetic_energy: float, window_steps: int,
                      ke_ratio: float, mass: float, d: float) -> str | None:
    """The early-stop rule at one sample: ``"empty"``, ``"arrested"`` (no exit for
    ``window_steps`` and kinetic energy [J] at most ``ke_ratio`` m g d per particle inside) or
    None. It reads only what a sample records, so it can be replayed on a run's samples
    (:func:`tpmsflow.speed_vs_error.replay_early_stop`)."""
    if n_inside == 0:
        return "empty"
    if steps_since_exit >= window_steps and kinetic_energy <= ke_ratio * n_inside * mass * params.GRAVITY * d:
        return "arrested"
    return None


def make_simulation(cell: xr.Dataset, settings: RunSettings, k_c: float, engine=None):
    """The engine's ``Simulation`` for ``cell`` at cohesion ``k_c`` [J m-3], powder at rest."""
    if engine is None:
        from . import dem as engine
    a = 0.5 * float(cell.attrs["L"])
    if not math.isclose(2 * a, settings.L, rel_tol=1e-6):
        raise ValueError(f"cell edge L = {2 * a} m differs from the configured L = {settings.L} m")
    kind = np.asarray(cell["kind"].values, np.int8)
    state = engine.make_state(
        np.ascontiguousarray(cell["position"].values, dtype=float),
        np.ascontiguousarray(cell["radius"].values, dtype=float),
        kind=np.where(kind == tpms.SHELL, engine.FROZEN, engine.FREE),
        density=settings.density,
    )
    mat = engine.Material(
        young=settings.young, poisson=settings.poisson, restitution=settings.restitution,
        friction=settings.friction, cohesion=float(k_c),
    )
    sleep = {}
    if settings.sleep_speed_over_sqrt_gd > 0:  # off unless asked for
        sleep = {"sleep_speed": settings.sleep_speed_over_sqrt_gd
                 * math.sqrt(params.GRAVITY * settings.d),
                 "sleep_time": settings.sleep_window_t_star * params.time_scale(settings.L)}
    return engine.Simulation(
        state, box_lo=(-a, -a, -a), box_hi=(a, a, a), material=mat, dt=settings.dt,
        gravity=(0.0, 0.0, -params.GRAVITY), max_overlap=settings.max_overlap_over_d,
        n_threads=settings.threads, skin=float(settings.skin_over_d) * settings.d,
        **sleep,
    )


def run_discharge(cell: xr.Dataset, settings: RunSettings, k_c: float, *, log=print, engine=None,
                  config: dict | None = None, sim=None, checkpoint=None,
                  checkpoint_interval: float = params.CHECKPOINT_INTERVAL, dump_dir=None) -> xr.Dataset:
    """Discharge ``cell`` at cohesion ``k_c`` [J m-3] with ``settings`` (:func:`tpmsflow.config.run_settings`).

    ``log`` receives progress lines (t*, retention, particle-steps/s, ETA). ``config`` (the full
    resolved config of the run) is recorded in the output's attributes. Returns the run Dataset.

    ``checkpoint``: path of a checkpoint file (``.npz``). Every ``checkpoint_interval`` seconds
    of wall time, and on SIGTERM or SIGINT (then the run exits with :class:`Interrupted`), the complete
    state is written there atomically (engine state with contact histories and exit records,
    sample buffers, loop position). If the file exists at start and belongs to this run (same
    cell, settings and k_c, same layout), the run resumes from it and its outputs are identical
    to an uninterrupted run's; a foreign or corrupted checkpoint is refused with a message, moved
    to ``<name>.refused``, and the run starts over. The file is removed when the run completes.

    ``dump_dir``: where particle dumps go when ``settings.dump_every_samples`` > 0
    (:mod:`tpmsflow.dumps`: the shell once, the powder every that many samples).
    """
    import numba

    wall0 = _time.perf_counter()
    revision = io.git_revision()  # the code the run starts with (the tree may change while it runs)
    d, L, dt = settings.d, settings.L, settings.dt
    T = params.time_scale(L)
    weight = params.particle_weight(d, settings.density)
    mass = params.particle_mass(d, settings.density)
    if sim is None:
        sim = make_simulation(cell, settings, k_c, engine=engine)

    # a regular clock: the run ends on a sample (duration rounded to whole sample intervals)
    every = max(1, int(round(settings.sample_interval / dt)))
    n_total = every * max(1, int(round(settings.duration / (every * dt))))
    sample_steps = np.arange(0, n_total + 1, every, dtype=np.int64)
    snap_ts = np.asarray(settings.snapshots_t_star, float)
    snap_steps = np.minimum(np.rint(snap_ts * T / dt).astype(np.int64), n_total)
    events = np.union1d(sample_steps, snap_steps)
    sample_index = {int(s): i for i, s in enumerate(sample_steps)}
    snap_index: dict[int, list[int]] = {}
    for i, s in enumerate(snap_steps):
        snap_index.setdefault(int(s), []).append(i)

    rec = _Recorder(len(sample_steps), len(snap_steps))
    n0 = int(sim.n_initial_free)
    window_steps = int(round(settings.early_stop_window_t_star * T / dt))
    loop = {"k": 0, "last_exit_step": 0, "last_evacuated": -1, "wall_before": 0.0}
    stop_reason, stop_step = "completed", None
    last_log = [_time.perf_counter()]
    ckpt = _Checkpointer(checkpoint, checkpoint_interval, _run_key(cell, settings, k_c), log,
                         threads=settings.threads)
    resumed = ckpt.resume(engine, rec, loop)
    if resumed is not None:
        sim = resumed
        n0 = int(sim.n_initial_free)

    eta = EtaEstimator()
    eta.update(_time.perf_counter(), sim.particle_steps, sim.step, sim.n_free)

    def progress(s, force=False):
        ckpt.maybe_save(s, rec, loop, wall0)
        now = _time.perf_counter()
        if not force and now - last_log[0] < settings.progress_interval:
            return
        last_log[0] = now
        el = now - wall0 + loop["wall_before"]
        rate = s.particle_steps / el if el > 0 else float("nan")
        eta.update(now, s.particle_steps, s.step, s.n_free)
        left, work, _ = eta.estimate(n_total)
        ret = s.n_inside / n0 if n0 else 0.0
        asleep = f"asleep = {s.n_asleep}  " if getattr(s, "sleep_steps", 0) else ""
        log(f"t* = {s.time / T:7.3f}  (step {s.step}/{n_total})  retention = {ret:.4f}  "
            f"inside = {s.n_inside}  {asleep}{rate:.3g} particle-steps/s  elapsed {_fmt_hms(el)}  "
            f"ETA {_fmt_hms(left)} ({work:.3g} particle-steps left at the recent cost, powder "
            f"projected at the recent outflow)")

    dump_every = int(settings.dump_every_samples)
    box = ((-0.5 * L,) * 3, (0.5 * L,) * 3)
    if dump_every and dump_dir is None:
        raise ValueError("dump_every_samples > 0 needs a dump_dir")
    if dump_every:
        from . import dumps

        dumps.dump_shell(dump_dir, sim, box)

    def record_sample(i):
        if dump_every and i % dump_every == 0:
            dumps.dump_powder(dump_dir, sim, box)
        rec.n_inside[i] = sim.n_inside
        rec.n_evacuated[i] = sim.n_evacuated
        rec.exits[i] = np.asarray(sim.exits_per_face(), np.int64)
        rec.kinetic_energy[i] = float(sim.kinetic_energy())
        rec.max_overlap[i] = sim.max_overlap()
        # cost so far (the speed-vs-error study replays early stops from these, tpmsflow.speed_vs_error)
        rec.elapsed_wall_time[i] = _time.perf_counter() - wall0 + loop["wall_before"]
        rec.cumulative_particle_steps[i] = sim.particle_steps

    def record_snapshot(j, arrested_flag):
        rec.snap_time[j] = sim.time
        rec.snap_arrested[j] = arrested_flag
        rec.slabs[j] = _slab(sim, d)
        rec.hists[j] = _histograms(sim, settings, d, weight)

    log(f"discharge: {n0} powder particles, k_c = {k_c:g} J m-3, L = {L:.4g} m, "
        f"{n_total} steps of {dt:g} s (t* end = {n_total * dt / T:.3f}), sample every {every} steps")
    with ckpt.sigterm_guard():
        while loop["k"] < len(events):
            ev = int(events[loop["k"]])
            if ev > sim.step:
                sim.run(ev - sim.step, callback=progress, every=min(every, 1000))
            loop["k"] += 1
            if ev in sample_index:
                record_sample(sample_index[ev])
            for j in snap_index.get(ev, []):
                record_snapshot(j, 0)
            if ev in sample_index:
                if sim.n_evacuated != loop["last_evacuated"]:
                    loop["last_evacuated"], loop["last_exit_step"] = sim.n_evacuated, ev
                if settings.early_stop and ev < n_total:
                    stop_reason = early_stop_reason(
                        sim.n_inside, ev - loop["last_exit_step"], sim.kinetic_energy(),
                        window_steps, settings.early_stop_ke_ratio, mass, d) or "completed"
                    if stop_reason != "completed":
                        stop_step = ev
                        break
    progress(sim, force=True)

    if stop_step is not None:
        i_last = sample_index[stop_step]
        log(f"early stop ({stop_reason}) at t* = {stop_step * dt / T:.3f}: "
            f"remaining samples filled with the final state and flagged arrested")
        for name in ("n_inside", "n_evacuated", "exits", "kinetic_energy", "max_overlap",
                     "elapsed_wall_time", "cumulative_particle_steps"):
            arr = getattr(rec, name)
            arr[i_last + 1:] = arr[i_last]
        rec.arrested[i_last + 1:] = 1
        for j, s in enumerate(snap_steps):
            if s > stop_step:
                record_snapshot(j, 1)

    wall = _time.perf_counter() - wall0 + loop["wall_before"]
    rate = sim.particle_steps / wall if wall > 0 else float("nan")
    ds = _assemble(cell, settings, k_c, rec, sample_steps, snap_ts, n0, d, L, dt, T)
    ds["wall_time"] = wall
    ds["particle_steps_per_s"] = rate
    ds["arrested_t_star"] = stop_step * dt / T if stop_step is not None else np.nan
    variables.annotate(ds)
    ds["arrested"].attrs.update(flag_values=np.array([0, 1], np.int8), flag_meanings="simulated filled_with_final_state")
    ds.attrs = io.provenance_attrs(
        f"tpmsflow discharge run: {cell.attrs.get('geometry', '?')}, k_c = {k_c:g} J m-3",
        package_version=__version__,
        git_revision=revision,
        source=f"tpmsflow {__version__} (git {revision}); numba {numba.__version__}; numpy {np.__version__}",
        numba_version=numba.__version__,
        numpy_version=np.__version__,
        n_threads=int(settings.threads),
        numba_threads=int(numba.get_num_threads()),
        wall_time_s=float(wall),
        particle_steps=int(sim.particle_steps),
        particle_steps_per_s=float(rate),
        neighbour_rebuilds=int(getattr(sim, "rebuilds", -1)),
        stop_reason=stop_reason,
        early_stop=int(bool(settings.early_stop)),
        config=json.dumps(config if config is not None else {}, sort_keys=True),
        settings=json.dumps(settings.as_dict(), sort_keys=True),
        shell_rule=str(cell.attrs.get("shell_rule", "")),
        shell_thickness=float(cell.attrs.get("shell_thickness", np.nan)),
        side=str(cell.attrs.get("side", "")),
        hostname=os.uname().nodename,
        cpu=io.cpu_model(),
    )
    ds.attrs["resumed_from_checkpoint"] = int(resumed is not None)
    if ckpt.written_by is not None:
        ds.attrs["checkpoint_git_revision"] = ckpt.written_by
    ckpt.remove()
    log(f"done: {stop_reason}, final retention {ds['retention'].values[-1]:.4f}, wall {_fmt_hms(wall)}, "
        f"{rate:.3g} particle-steps/s")
    return ds


def _assemble(cell, settings, k_c, rec, sample_steps, snap_ts, n0, d, L, dt, T) -> xr.Dataset:
    time = sample_steps * dt
    n_slab = max([len(s[0]) for s in rec.slabs] + [1])
    slab = {k: np.full((len(snap_ts), n_slab), np.nan) for k in ("x", "z", "vz")}
    counts = np.zeros(len(snap_ts), np.int64)
    for j, (x, z, vz) in enumerate(rec.slabs):
        counts[j] = len(x)
        slab["x"][j, :len(x)], slab["z"][j, :len(x)], slab["vz"][j, :len(x)] = x, z, vz
    h0 = rec.hists[0]
    o_edges, f_edges = h0["o_edges"], h0["f_edges"]
    kind = np.asarray(cell["kind"].values)
    pos = np.asarray(cell["position"].values)
    shell_sel = (kind == tpms.SHELL) & (np.abs(pos[:, 1]) < 0.5 * d)
    retention = rec.n_inside / n0 if n0 else np.zeros(len(time))
    ds = xr.Dataset(
        {
            "retention": ("time", retention),
            "n_inside": ("time", rec.n_inside),
            "n_evacuated": ("time", rec.n_evacuated),
            "exits": (("time", "face"), rec.exits),
            "kinetic_energy": ("time", rec.kinetic_energy),
            "max_overlap": ("time", rec.max_overlap),
            "max_overlap_over_d": ("time", rec.max_overlap / d),
            "arrested": ("time", rec.arrested),
            "elapsed_wall_time": ("time", rec.elapsed_wall_time),
            "cumulative_particle_steps": ("time", rec.cumulative_particle_steps),
            "snapshot_arrested": ("snapshot", rec.snap_arrested),
            "slab_count": ("snapshot", counts),
            "slab_x": (("snapshot", "slab"), slab["x"].astype(np.float32)),
            "slab_z": (("snapshot", "slab"), slab["z"].astype(np.float32)),
            "slab_vz": (("snapshot", "slab"), slab["vz"].astype(np.float32)),
            "shell_slab_x": ("shell_slab", pos[shell_sel, 0].astype(np.float32)),
            "shell_slab_z": ("shell_slab", pos[shell_sel, 2].astype(np.float32)),
            "n_contacts": ("snapshot", np.array([h["n_contacts"] for h in rec.hists], np.int64)),
            "overlap_hist": (("snapshot", "overlap_bin"), np.stack([h["overlap_hist"] for h in rec.hists])),
            "force_hist": (("snapshot", "force_bin"), np.stack([h["force_hist"] for h in rec.hists])),
            "overlap_overflow": ("snapshot", np.array([h["overlap_overflow"] for h in rec.hists], np.int64)),
            "force_overflow": ("snapshot", np.array([h["force_overflow"] for h in rec.hists], np.int64)),
            "overlap_bin_bounds": (("overlap_bin", "bounds"), np.stack([o_edges[:-1], o_edges[1:]], axis=1)),
            "force_bin_bounds": (("force_bin", "bounds"), np.stack([f_edges[:-1], f_edges[1:]], axis=1)),
            "n_powder_initial": ((), n0),
            "n_shell": ((), int(np.count_nonzero(kind == tpms.SHELL))),
        },
        coords={
            "time": ("time", time),
            "t_star": ("time", time / T),
            "face": ("face", np.array(FACES)),
            "snapshot": ("snapshot", snap_ts),
            "snapshot_time": ("snapshot", rec.snap_time),
            "overlap_bin": ("overlap_bin", 0.5 * (o_edges[:-1] + o_edges[1:])),
            "force_bin": ("force_bin", 0.5 * (f_edges[:-1] + f_edges[1:])),
            "geometry": ((), str(cell.attrs.get("geometry", "unknown"))),
            "k_c": ((), float(k_c)),
            "seed": ((), int(cell.attrs.get("seed", -1))),
            "L": ((), float(L)),
            "d": ((), float(d)),
        },
    )
    return ds
