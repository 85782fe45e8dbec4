"""Export a carved TPMS cell to LIGGGHTS and run the discharge scene beside our engine (issue 5).

A carved cell (NetCDF, docs/interfaces.md: ``position``, ``radius``, ``kind`` 0 = powder,
1 = shell) becomes

- a LIGGGHTS data file (``atom_style granular``: ``id type diameter density x y z``; type 1 =
  powder, type 2 = shell; box = the cube [-L/2, L/2]^3), and
- an input deck with the study's settings (docs/model.md §2): SI units (every value in the deck is SI,
  consistently; the study used ``micro``, which changes no physics), ``boundary f f f`` (a
  particle leaving the cube is lost, i.e. evacuated), the shell a group frozen with
  ``fix freeze`` and not integrated (so m* is the powder particle's mass), shell-shell pairs
  excluded from the neighbour list (they never interact), ``pair_style gran model hertz
  tangential history cohesion sjkr`` (rolling friction off), ``soft_particles yes`` (E < 5 MPa),
  skin 5 µm, gravity 9.81 m/s² along -z, Δt = 1 µs, and a thermo line every sample interval with
  the powder count inside the cube (retention), the kinetic energy and the mean contact number.

``--run`` then runs the same cell at k_c = 0 and 35 kJ/m³ in LIGGGHTS and in our engine (same
settings, ``tpmsflow.discharge.make_simulation``) and prints wall time, the retention curves,
kinetic energy and mean contact number per sample, side by side; ``--json`` keeps them.

    python benchmarks/export_liggghts.py --cell results/cells/schwarz_p_L30_seed1_level_set.nc --out /tmp/lig
    python benchmarks/export_liggghts.py --L-over-d 40 --run --t-end 8.25     # the issue's scene
    python benchmarks/export_liggghts.py --L-over-d 40 --run --t-end 1.65 --kc 0   # a short look

Without ``--cell`` a Schwarz-P cell (level-set shell, 4 d, negative side) is made from a new
packing (``tpmsflow.packing.make_packing``, seed ``--seed``) and cached in ``--out``.

Differences that remain (stated, not hidden): LIGGGHTS removes a lost particle only when it
rebuilds its neighbour list (our engine flags it when its centre leaves and removes it at the
next rebuild); the retention column here counts powder inside the cube, so both are the same
count. LIGGGHTS always runs to ``--t-end``; our engine stops early once the cell is arrested
(``--no-early-stop`` switches that off), filling the remaining samples with the final state, as
``tpmsflow.discharge`` does.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import time
from pathlib import Path

import numpy as np
import xarray as xr

from tpmsflow import params
from tpmsflow.dem import FREE, FROZEN

SKIN = 5e-6          # [m] the study's neighbour skin
KC_CASES = (0.0, 35e3)
LIGGGHTS_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
                "OMP_NUM_THREADS": "1"}


# ------------------------------------------------------------------------------ the cell
def make_cell(L_over_d: float, seed: int, out: Path, geometry: str = "schwarz_p") -> Path:
    """Packing + carved cell (level-set shell, 4 d, negative side), cached as NetCDF."""
    from tpmsflow import packing, tpms

    path = out / f"{geometry}_L{L_over_d:g}_seed{seed}_level_set.nc"
    if path.exists():
        return path
    t0 = time.perf_counter()
    pk = packing.make_packing(L_over_d * params.D_PARTICLE, seed=seed)
    cell = tpms.carve(pk, geometry, rule="level_set")
    tpms.save_carved(cell, path)
    print(f"# made {path} in {time.perf_counter() - t0:.0f} s: {cell.attrs['n_powder']} powder, "
          f"{cell.attrs['n_shell']} shell", flush=True)
    return path


def load_cell(path) -> xr.Dataset:
    with xr.open_dataset(path) as ds:
        return ds.load()


def write_data(cell: xr.Dataset, path: Path, density: float = params.DENSITY) -> dict:
    """LIGGGHTS data file of ``cell``: type 1 powder, type 2 shell, zero velocities."""
    pos = np.asarray(cell["position"].values, float)
    rad = np.asarray(cell["radius"].values, float)
    kind = np.asarray(cell["kind"].values, np.int8)
    a = 0.5 * float(cell.attrs["L"])
    # LIGGGHTS drops atoms outside [lo, hi) at read_data: the packing keeps centres in [-a, a)
    assert np.all(pos >= -a) and np.all(pos < a), "a centre lies outside the cube"
    typ = np.where(kind == FROZEN, 2, 1)
    with open(path, "w") as f:
        f.write(f"tpmsflow carved cell {cell.attrs.get('geometry', '?')} L = {2 * a!r} m, "
                f"{int((kind == FREE).sum())} powder (type 1), {int((kind == FROZEN).sum())} shell (type 2)\n\n")
        f.write(f"{len(pos)} atoms\n2 atom types\n\n")
        for ax in "xyz":
            f.write(f"{-a!r} {a!r} {ax}lo {ax}hi\n")
        f.write("\nAtoms\n\n")
        for i, (t, r, x) in enumerate(zip(typ.tolist(), rad.tolist(), pos.tolist())):
            f.write(f"{i + 1} {t} {2 * r!r} {density!r} {x[0]!r} {x[1]!r} {x[2]!r}\n")
    return {"n_powder": int((kind == FREE).sum()), "n_shell": int((kind == FROZEN).sum()), "a": a}


def material_fixes(young, poisson, restitution, friction, kc=None) -> str:
    """LIGGGHTS ``fix property/global`` lines of one material for atom types 1 and 2 (SI):
    Young's modulus [Pa], Poisson ratio, restitution, friction, and the SJKR cohesion energy
    density ``kc`` [J m-3] unless None (also used by ``compare_peers.py``)."""
    E, nu, e, mu = young, poisson, restitution, friction
    lines = [f"fix m1 all property/global youngsModulus peratomtype {E!r} {E!r}",
             f"fix m2 all property/global poissonsRatio peratomtype {nu!r} {nu!r}",
             f"fix m3 all property/global coefficientRestitution peratomtypepair 2 "
             f"{e!r} {e!r} {e!r} {e!r}",
             f"fix m4 all property/global coefficientFriction peratomtypepair 2 "
             f"{mu!r} {mu!r} {mu!r} {mu!r}"]
    if kc is not None:
        lines.append(f"fix m5 all property/global cohesionEnergyDensity peratomtypepair 2 "
                     f"{kc!r} {kc!r} {kc!r} {kc!r}")
    return "\n".join(lines) + "\n"


def deck(kc: float, a: float, every: int, material=None) -> str:
    """The study's input deck (docs/model.md §2) for the data file written by :func:`write_data`."""
    m = material or {"young": params.YOUNG, "poisson": params.POISSON,
                     "restitution": params.RESTITUTION, "friction": params.FRICTION}
    fixes = material_fixes(m["young"], m["poisson"], m["restitution"], m["friction"], kc)
    return f"""# tpmsflow export_liggghts: discharge of a carved TPMS cell, the study's settings (docs/model.md §2)
# SI units throughout. Override: -var data FILE -var steps N -var every N
variable data  index data.cell
variable steps index 250000
variable every index {every}
atom_style     granular
atom_modify    map array
boundary       f f f
newton         off
communicate    single vel yes
units          si
soft_particles yes  # LIGGGHTS refuses E < 5e6 Pa otherwise
read_data      ${{data}}
group          powder type 1
group          shell type 2
neighbor       {SKIN!r} bin
neigh_modify   delay 0 exclude type 2 2   # shell-shell pairs never interact
{fixes}pair_style     gran model hertz tangential history cohesion sjkr
pair_coeff     * *
timestep       {params.DT!r}
fix frz shell freeze                  # the shell is frozen ...
fix gravi powder gravity {params.GRAVITY!r} vector 0.0 0.0 -1.0
fix integr powder nve/sphere          # ... and never integrated
region cube block {-a!r} {a!r} {-a!r} {a!r} {-a!r} {a!r} units box
variable nin equal count(powder,cube)
variable npow equal count(powder)
compute nc all contact/atom
compute sumc powder reduce sum c_nc
compute rke powder erotate/sphere
thermo_style   custom step atoms v_nin v_npow ke c_rke c_sumc cpu
thermo_modify  lost ignore norm no
thermo         ${{every}}
run            ${{steps}}
"""


_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")


def run_liggghts(data: Path, deck_path: Path, steps: int, every: int, cores: int, n0: int,
                 log_path: Path) -> dict:
    exe = ["liggghts", "-in", str(deck_path), "-var", "data", str(data), "-var", "steps",
           str(steps), "-var", "every", str(every), "-log", "none"]
    if cores > 1:
        exe = ["mpirun", "-np", str(cores), "--bind-to", "core", *exe]
    t0 = time.perf_counter()
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(log_path, "w") as logf:
        p = subprocess.run(exe, stdout=logf, stderr=subprocess.STDOUT, text=True,
                           env=dict(os.environ, **LIGGGHTS_ENV), cwd=data.parent)
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter() - t0
    cpu = ru1.ru_utime - ru0.ru_utime + ru1.ru_stime - ru0.ru_stime
    out = log_path.read_text()
    m = _LOOP.search(out)
    if p.returncode != 0 or m is None:
        raise RuntimeError(f"LIGGGHTS failed (rc {p.returncode}), see {log_path}")
    lines = out[:m.start()].splitlines()
    hdr = max(i for i, ln in enumerate(lines) if ln.split()[:1] == ["Step"])
    cols = [c[2:] if c.startswith(("c_", "v_")) else c for c in lines[hdr].split()]
    rows = []
    for ln in lines[hdr + 1:]:
        f = ln.split()
        if len(f) == len(cols):
            try:
                rows.append([float(x) for x in f])
            except ValueError:
                pass
    t = np.array(rows)
    c = {name: t[:, i] for i, name in enumerate(cols)}
    return {"step": c["Step"].astype(int), "retention": c["nin"] / n0,
            "ke": c["KinEng"] + c["rke"], "z": c["sumc"] / np.maximum(c["npow"], 1),
            "wall_s": wall, "cpu_s": cpu, "loop_s": float(m.group(1)), "cores": cores}


# ------------------------------------------------------------------------------ ours
def run_ours(cell: xr.Dataset, kc: float, steps: int, every: int, threads: int,
             early_stop: bool, window_t_star=0.5, ke_ratio=0.01) -> dict:
    """Our engine on the same cell, sampled every ``every`` steps (``discharge`` early stop)."""
    from tpmsflow import discharge

    L, d = float(cell.attrs["L"]), float(cell.attrs["d"])
    settings = {"L": L, "density": params.DENSITY, "young": params.YOUNG,
                "poisson": params.POISSON, "restitution": params.RESTITUTION,
                "friction": params.FRICTION, "dt": params.DT, "max_overlap_over_d": 0.15,
                "threads": threads}
    t0, c0 = time.perf_counter(), time.process_time()
    sim = discharge.make_simulation(cell, settings, kc)
    n0 = sim.n_initial_free
    T = params.time_scale(L)
    window = int(round(window_t_star * T / params.DT))
    mass = params.particle_mass(d)
    rec = {"step": [0], "retention": [1.0], "ke": [sim.kinetic_energy()], "z": [_mean_z(sim)]}
    last_exit, last_evac, stopped = 0, sim.n_evacuated, None
    while sim.step < steps:
        sim.run(min(every, steps - sim.step))
        rec["step"].append(sim.step)
        rec["retention"].append(sim.n_inside / n0)
        rec["ke"].append(sim.kinetic_energy())
        rec["z"].append(_mean_z(sim))
        if sim.n_evacuated != last_evac:
            last_evac, last_exit = sim.n_evacuated, sim.step
        if early_stop and sim.step < steps:
            limit = ke_ratio * sim.n_inside * mass * params.GRAVITY * d
            if sim.n_inside == 0 or (sim.step - last_exit >= window and sim.kinetic_energy() <= limit):
                stopped = sim.step
                break
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    out = {k: np.asarray(v) for k, v in rec.items()}
    if stopped is not None:  # fill the clock with the final state, as tpmsflow.discharge does
        extra = np.arange(stopped + every, steps + 1, every)
        out["step"] = np.concatenate([out["step"], extra])
        for k in ("retention", "ke", "z"):
            out[k] = np.concatenate([out[k], np.full(extra.size, out[k][-1])])
    out.update(wall_s=wall, cpu_s=cpu, stopped_step=stopped, particle_steps=sim.particle_steps,
               threads=threads)
    return out


def _warm_up(cell, threads):
    """Compile the engine on a small piece of the cell so our wall time excludes JIT."""
    from tpmsflow import discharge

    L = float(cell.attrs["L"])
    keep = np.all(np.abs(cell["position"].values) < 0.15 * L, axis=1)
    small = cell.isel(particle=np.flatnonzero(keep))
    settings = {"L": L, "density": params.DENSITY, "young": params.YOUNG,
                "poisson": params.POISSON, "restitution": params.RESTITUTION,
                "friction": params.FRICTION, "dt": params.DT, "max_overlap_over_d": 0.15,
                "threads": threads}
    discharge.make_simulation(small, settings, 1.0).run(20)


def _mean_z(sim) -> float:
    c = sim.contacts()
    jf = np.asarray(c["j_frozen"], bool)
    return (2 * np.count_nonzero(~jf) + np.count_nonzero(jf)) / max(sim.n_free, 1)


# ------------------------------------------------------------------------------ main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--cell", help="carved cell NetCDF; default: make Schwarz-P at --L-over-d")
    ap.add_argument("--L-over-d", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="/tmp/tpmsflow_liggghts")
    ap.add_argument("--run", action="store_true", help="run LIGGGHTS and ours side by side")
    ap.add_argument("--kc", type=float, nargs="+", default=[params.kc_to_kj(k) for k in KC_CASES],
                    help="[kJ m-3]")
    ap.add_argument("--t-end", type=float, default=8.25, help="t* = t / sqrt(2L/g)")
    ap.add_argument("--sample", type=float, default=0.165, help="sampling interval, t*")
    ap.add_argument("--cores", type=int, default=1, help="LIGGGHTS MPI ranks = our threads")
    ap.add_argument("--no-early-stop", action="store_true")
    ap.add_argument("--codes", nargs="+", default=["liggghts", "ours"], choices=["liggghts", "ours"])
    ap.add_argument("--json", help="write the curves here")
    args = ap.parse_args(argv)
    out = Path(args.out).resolve()  # LIGGGHTS runs with its cwd there: relative paths would break
    out.mkdir(parents=True, exist_ok=True)
    cell_path = Path(args.cell) if args.cell else make_cell(args.L_over_d, args.seed, out)
    cell = load_cell(cell_path)
    L = float(cell.attrs["L"])
    T = params.time_scale(L)
    every = max(1, int(round(args.sample * T / params.DT)))
    steps = every * max(1, int(round(args.t_end * T / (every * params.DT))))
    data = out / f"data.{cell_path.stem}"
    info = write_data(cell, data)
    decks = {}
    for kc in args.kc:
        decks[kc] = out / f"in.discharge_{cell_path.stem}_kc{kc:g}"
        decks[kc].write_text(deck(params.kc_to_si(kc), info["a"], every))
    print(f"# cell {cell_path}: L = {L / params.D_PARTICLE:g} d, {info['n_powder']} powder, "
          f"{info['n_shell']} shell; data {data}; decks {', '.join(map(str, decks.values()))}")
    print(f"# {steps} steps (t* end = {steps * params.DT / T:.3f}), sample every {every} steps; "
          f"{args.cores} core(s); load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}",
          flush=True)
    if not args.run:
        return
    if "ours" in args.codes:
        _warm_up(cell, args.cores)
    results = {}
    for kc in args.kc:
        res = {}
        for code in args.codes:
            if code == "liggghts":
                res[code] = run_liggghts(data, decks[kc], steps, every, args.cores, info["n_powder"],
                                         out / f"log.{cell_path.stem}_kc{kc:g}")
            else:
                res[code] = run_ours(cell, params.kc_to_si(kc), steps, every, args.cores,
                                     early_stop=not args.no_early_stop)
            print(f"# k_c = {kc:g} kJ/m3 {code}: wall {res[code]['wall_s']:.1f} s, CPU "
                  f"{res[code]['cpu_s']:.1f} s  load "
                  f"{os.getloadavg()[0]:.2f}", flush=True)
        results[kc] = res
        report(kc, res, T, every)
    if args.json:
        Path(args.json).write_text(json.dumps(
            {f"{kc:g}": {c: {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items()}
                         for c, r in res.items()} for kc, res in results.items()}, indent=1))


def report(kc, res, T, every):
    codes = list(res)
    print(f"\n## k_c = {kc:g} kJ/m3: " + ", ".join(
        f"{c} wall {res[c]['wall_s']:.1f} s (CPU {res[c]['cpu_s']:.1f} s)" for c in codes)
        + (f"; LIGGGHTS / ours = {res['liggghts']['wall_s'] / res['ours']['wall_s']:.2f} wall, "
           f"{res['liggghts']['cpu_s'] / res['ours']['cpu_s']:.2f} CPU"
           if set(codes) == {"liggghts", "ours"} else ""))
    if "ours" in res and res["ours"].get("stopped_step"):
        print(f"   (ours stopped early, arrested, at t* = {res['ours']['stopped_step'] * params.DT / T:.3f})")
    print("| t* | " + " | ".join(f"retention {c}" for c in codes) + " | "
          + " | ".join(f"KE {c} [J]" for c in codes) + " | " + " | ".join(f"Z {c}" for c in codes) + " |")
    print("|---" * (1 + 3 * len(codes)) + "|")
    steps = res[codes[0]]["step"]
    for i, s in enumerate(steps):
        vals = []
        for key, fmt in (("retention", "{:.4f}"), ("ke", "{:.3e}"), ("z", "{:.3f}")):
            for c in codes:
                st = np.asarray(res[c]["step"])
                j = np.flatnonzero(st == s)
                vals.append(fmt.format(res[c][key][j[0]]) if j.size else "-")
        print(f"| {s * params.DT / T:.3f} | " + " | ".join(vals) + " |")
    print(flush=True)


if __name__ == "__main__":
    main()
