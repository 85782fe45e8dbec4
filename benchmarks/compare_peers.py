"""Side-by-side benchmark of tpmsflow's engine against LIGGGHTS and LAMMPS (issue 5).

Every code runs the *same scene*: the same free spheres (same ids, positions, velocities, spins,
written once to a data file ``id type diameter density x y z`` that the peers read and that we
load back, bit for bit), the same box, the same floor, the same material (docs/model.md §2), the same
skin (0.15 d), Δt = 1 µs and the same number of steps.

Walls: our engine has no plane walls, so the scene has none. The walls are *frozen spheres*
(type 2, square lattice of spacing d): a floor and four side walls 0.02 d clear of the free
spheres (type 1), open at the top, in an open box (``boundary f f f``) with 5 d of room on
every side, so nothing leaves it during a benchmark. The peers get exactly those walls: a
group ``wall`` frozen with ``fix freeze`` (so the pair style takes the free particle's mass as
m*), not integrated, no gravity on it, and ``neigh_modify exclude type 2 2`` (our engine never
looks at frozen-frozen pairs either). The peers' six plane walls of ``/work/shared/peers`` are
*not* used (a pack without side walls slumps: it never settles).

Scenes
    ``dense``:   our own random packing (``tpmsflow.packing.make_packing``, phi = 0.62) of ~N
                 spheres, cut as a cube and set on the floor, settled by our engine for
                 ``--settle`` steps without cohesion (not timed); every code then starts from that
                 settled bed (above 100k particles the settling uses Δt = 2 µs, e = 0.3 and half
                 the steps, to save time; positions, velocities and spins; no contact history: the data file
                 cannot carry it, so every code starts with empty springs). The SJKR case starts
                 from the same non-cohesive bed.
    ``falling``: FCC lattice at spacing 1.08 d (jitter 0.03 d, as /work/shared/peers/make_packing.py),
                 at rest 0.5 d above the floor, falling: few contacts, the cost of the bookkeeping.

Codes
    ``ours``      tpmsflow ``Simulation``, 1 thread or 2 Numba threads (``n_threads``)
    ``liggghts``  LIGGGHTS-PUBLIC (Debian ``liggghts``): ``pair_style gran model hertz tangential
                  history [cohesion sjkr]``, ``soft_particles yes``
    ``lammps``    LAMMPS (Debian ``lmp``): ``pair_style granular hertz/material ... tangential
                  mindlin NULL 1.0 0.5 damping tsuji`` (no cohesion: k_c = 0 cases only)
    ``lammps_hh`` LAMMPS classic ``gran/hertz/history`` (constant-coefficient damping, a slightly
                  different law; /work/shared/peers/in.lammps_hh_bench_50k), k_c = 0 only
Peers run at 1 core (one process) and 2 cores (``mpirun -np 2 --bind-to core``).

Rates: particle-steps/s = N_free x steps / wall time of the stepping loop, for every code
(the peers' "Loop time", which excludes setup and reading the data file; ours: the time of
``sim.run(steps)`` after JIT compilation and the initial neighbour build). The frozen floor
spheres are not counted in N_free for any code. Each (case, code, cores) is run ``--repeats``
times, alternating codes and core counts, and the median is printed.

    python benchmarks/compare_peers.py --check                  # physics check (1 core, few steps)
    python benchmarks/compare_peers.py --n 50000 --scene dense  # one case, timed
    python benchmarks/compare_peers.py                          # everything (~1 h on 2 quiet cores)
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from export_liggghts import material_fixes  # noqa: E402

from tpmsflow import params  # noqa: E402
from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state  # noqa: E402
from tpmsflow.dem.scenes import floor_of_frozen, settling_pack  # noqa: E402

D = params.D_PARTICLE
RHO = params.DENSITY
SKIN = 0.15 * D
KC_SJKR = 35e3
CODES = ("ours", "liggghts", "lammps", "lammps_hh")
PEER_BIN = {"liggghts": "liggghts", "lammps": "lmp", "lammps_hh": "lmp"}
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
           "OMP_NUM_THREADS": "1"}


# ---------------------------------------------------------------------------------- install
def ensure_peers(install: bool = True) -> dict:
    """Paths of liggghts, lmp, mpirun; apt-get installs the Debian packages if one is missing."""
    need = {"liggghts": "liggghts", "lmp": "lammps", "mpirun": "openmpi-bin"}
    missing = [pkg for exe, pkg in need.items() if shutil.which(exe) is None]
    if missing and install:
        print(f"# installing {' '.join(missing)} with apt-get (takes a few minutes)", flush=True)
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        r = subprocess.run(["apt-get", "install", "-y", *missing], env=env)
        if r.returncode != 0:
            subprocess.run(["apt-get", "update"], env=env, check=True)
            subprocess.run(["apt-get", "install", "-y", *missing], env=env, check=True)
    return {exe: shutil.which(exe) for exe in need}


# ---------------------------------------------------------------------------------- scenes
#: above this many particles the bed is settled faster (a preparation, not a benchmark): Δt = 2 µs
#: (a contact still spans 7-11 steps) and e = 0.3, for half the steps; measured on 200k
FAST_SETTLE_N = 100_000


def _settle(state, lo, hi, steps, threads, fast=False):
    mat = Material(restitution=0.3) if fast else Material()
    sim = Simulation(state, lo, hi, mat, dt=2 * params.DT if fast else params.DT, skin=SKIN,
                     n_threads=threads)
    sim.run(steps)
    return sim


def frozen_box(free, d=D, gap=0.02):
    """Floor + four side walls of frozen spheres (square lattice, spacing d) around ``free``
    (centres), each wall's inner surface ``gap`` x d clear of the nearest free sphere; open top,
    walls 3 d higher than the highest free sphere."""
    lo = free.min(axis=0) - (1.0 + gap) * d   # wall-sphere centres
    hi = free.max(axis=0) + (1.0 + gap) * d
    top = free[:, 2].max() + 3 * d
    xs = np.arange(lo[0], hi[0] + 0.5 * d, d)
    ys = np.arange(lo[1], hi[1] + 0.5 * d, d)
    zs = np.arange(lo[2] + d, top, d)
    hi_x, hi_y = xs[-1], ys[-1]  # the lattice may overshoot hi: keep the walls on it
    hi_x, hi_y = max(hi_x, hi[0]), max(hi_y, hi[1])
    parts = [floor_of_frozen(0, 0, 0, d)[:0]]
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    parts.append(np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, lo[2])], 1))     # floor
    for x in (lo[0], hi_x):                                                            # x walls
        a, b = np.meshgrid(ys, zs, indexing="ij")
        parts.append(np.stack([np.full(a.size, x), a.ravel(), b.ravel()], 1))
    xin = xs[(xs > lo[0] + 0.5 * d) & (xs < hi_x - 0.5 * d)]
    for y in (lo[1], hi_y):                                                            # y walls
        a, b = np.meshgrid(xin, zs, indexing="ij")
        parts.append(np.stack([a.ravel(), np.full(a.size, y), b.ravel()], 1))
    return np.concatenate(parts)


def boxed_state(free, d=D):
    wall = frozen_box(free, d)
    pos = np.concatenate([free, wall])
    kind = np.concatenate([np.full(len(free), FREE), np.full(len(wall), FROZEN)]).astype(np.int8)
    state = make_state(pos, d / 2, kind=kind, density=RHO)
    return state, pos.min(axis=0) - 5 * d, pos.max(axis=0) + 5 * d


def random_pack(n, seed=1):
    """Our own random packing (``tpmsflow.packing``, phi = 0.62, max overlap 2e-3 d) of ~n
    spheres, cut as a cube [0, L)^3: a dense pack with no lattice."""
    from tpmsflow.packing import make_packing

    L = (n * np.pi / 6 / params.PHI) ** (1 / 3) * D
    ds = make_packing(L, seed=seed)
    return np.asarray(ds["position"].values, float) + 0.5 * L


def settle_steps(n, settle=0):
    if settle:
        return settle
    L_over_d = (n * np.pi / 6 / params.PHI) ** (1 / 3)
    return int(round(6000 * np.sqrt(L_over_d / 20) / 100) * 100)


def build_scene(n, scene, workdir: Path, settle: int, threads: int) -> dict:
    """Arrays of the scene (all particles: free first, then frozen) + its data file, cached."""
    settle = settle_steps(n, settle)
    fast = n >= FAST_SETTLE_N
    if fast:
        settle //= 2
    tag = f"{scene}_{n}" + (f"_settle{settle}" + ("_fast" if fast else "") if scene == "dense" else "")
    npz, data = workdir / f"scene_{tag}.npz", workdir / f"data.{tag}"
    if npz.exists() and data.exists():
        z = dict(np.load(npz))
        z["data"] = data
        return z
    if scene == "dense":
        state, lo, hi = boxed_state(random_pack(n))
    elif scene == "falling":
        st0, _, _ = settling_pack(n)  # FCC spacing 1.08 d, jitter 0.03 d (as the peers' lattice)
        state, lo, hi = boxed_state(st0.x[st0.kind == FREE])
    else:
        raise ValueError(scene)
    free = state.kind == FREE
    x, v, w = state.x.copy(), state.v.copy(), state.w.copy()
    info = ""
    if scene == "dense" and settle > 0:
        t0 = time.perf_counter()
        sim = _settle(state, lo, hi, settle, threads, fast)
        assert sim.n_inside == sim.n_initial_free, "a particle left the box while settling"
        rows = np.searchsorted(state.pid, sim.pid)  # pid are 0..N-1 in state order
        x[rows], v[rows], w[rows] = sim.x, sim.v, sim.w
        ke = sim.kinetic_energy()
        info = (f"settled {settle} steps" + (" (dt 2 us, e 0.3)" if fast else "") + f" in {time.perf_counter() - t0:.0f} s: KE = {ke:.3e} J "
                f"({ke / (sim.n_free * params.particle_weight() * D):.2e} m g d per particle)")
        print(f"# {tag}: {info}", flush=True)
    order = np.concatenate([np.flatnonzero(free), np.flatnonzero(~free)])
    z = {"x": x[order], "v": v[order], "w": w[order], "kind": state.kind[order],
         "radius": state.radius[order], "lo": np.asarray(lo, float), "hi": np.asarray(hi, float)}
    write_data(data, z, f"tpmsflow compare_peers scene {tag} {info}")
    # read the data file back so our engine starts from exactly the numbers the peers read
    z.update(read_data(data, len(order)))
    np.savez(npz, **z)
    z["data"] = data
    return z


def write_data(path: Path, z: dict, title: str):
    """LAMMPS/LIGGGHTS data file: Atoms ``id type diameter density x y z`` + Velocities."""
    n = len(z["x"])
    typ = np.where(z["kind"] == FROZEN, 2, 1)
    with open(path, "w") as f:
        f.write(f"{title}\n\n{n} atoms\n2 atom types\n\n")
        for a, ax in enumerate("xyz"):
            f.write(f"{float(z['lo'][a])!r} {float(z['hi'][a])!r} {ax}lo {ax}hi\n")
        f.write("\nAtoms\n\n")
        # repr of a Python float: shortest string that reads back to the same double
        for i, (t, r, x) in enumerate(zip(typ.tolist(), z["radius"].tolist(), z["x"].tolist())):
            f.write(f"{i + 1} {t} {2 * r!r} {RHO!r} {x[0]!r} {x[1]!r} {x[2]!r}\n")
        f.write("\nVelocities\n\n")
        for i, (v, w) in enumerate(zip(z["v"].tolist(), z["w"].tolist())):
            f.write(f"{i + 1} {v[0]!r} {v[1]!r} {v[2]!r} {w[0]!r} {w[1]!r} {w[2]!r}\n")


def read_data(path: Path, n: int) -> dict:
    lines = Path(path).read_text().splitlines()
    ia = lines.index("Atoms") + 2
    iv = lines.index("Velocities") + 2
    atoms = np.array([ln.split() for ln in lines[ia:ia + n]], float)
    vel = np.array([ln.split() for ln in lines[iv:iv + n]], float)
    return {"x": atoms[:, 4:7].copy(), "radius": 0.5 * atoms[:, 2], "v": vel[:, 1:4].copy(),
            "w": vel[:, 4:7].copy(), "kind": np.where(atoms[:, 1] == 2, FROZEN, FREE).astype(np.int8)}


# ---------------------------------------------------------------------------------- decks
def liggghts_deck(kc: float, check: bool) -> str:
    coh = " cohesion sjkr" if kc > 0 else ""
    fixes = material_fixes(params.YOUNG, params.POISSON, params.RESTITUTION, params.FRICTION,
                           kc if kc > 0 else None)
    return f"""# tpmsflow compare_peers: LIGGGHTS, free spheres (type 1) on a frozen-sphere floor (type 2)
atom_style     granular
atom_modify    map array
boundary       f f f
newton         off
communicate    single vel yes
units          si
soft_particles yes  # LIGGGHTS refuses E < 5e6 Pa otherwise
read_data      ${{data}}
group          free type 1
group          wall type 2
neighbor       {SKIN!r} bin
neigh_modify   delay 0 exclude type 2 2
{fixes}pair_style     gran model hertz tangential history{coh}
pair_coeff     * *
timestep       {params.DT!r}
fix frz wall freeze
fix gravi free gravity {params.GRAVITY!r} vector 0.0 0.0 -1.0
fix integr free nve/sphere
{_thermo(check)}"""


def lammps_deck(kc: float, check: bool, classic: bool) -> str:
    assert kc == 0, "LAMMPS has no SJKR"
    if classic:
        pair = ("pair_style     gran/hertz/history 1.545788e6 1.909502e6 2.7517e10 1.3758e10 0.5 1\n"
                "pair_coeff     * *")
    else:
        pair = ("pair_style     granular\npair_coeff     * * hertz/material 2.11e6 0.64 0.3 "
                "tangential mindlin NULL 1.0 0.5 damping tsuji")
    return f"""# tpmsflow compare_peers: LAMMPS, free spheres (type 1) on a frozen-sphere floor (type 2)
units          si
atom_style     sphere
atom_modify    map array
boundary       f f f
comm_modify    vel yes
newton         off
read_data      ${{data}}
group          free type 1
group          wall type 2
neighbor       {SKIN!r} bin
neigh_modify   delay 0 every 1 check yes exclude type 2 2
{pair}
timestep       1e-6
fix frz wall freeze
fix grav free gravity 9.81 vector 0.0 0.0 -1.0
fix integ free nve/sphere
{_thermo(check)}"""


def _thermo(check: bool) -> str:
    # contact counts only in checks: compute contact/atom builds its own neighbour list
    if check:
        return """compute nc all contact/atom
compute sumc free reduce sum c_nc
compute rke free erotate/sphere
thermo_style   custom step atoms ke c_rke c_sumc cpu
thermo_modify  lost ignore norm no
thermo         ${steps}
run            ${steps}
"""
    return """thermo_style   custom step atoms ke cpu
thermo_modify  lost ignore norm no
thermo         ${steps}
run            ${steps}
"""


# ---------------------------------------------------------------------------------- runners
_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def run_peer(code, cores, scene, kc, steps, workdir: Path, check=False, timeout=3600) -> dict:
    deck = workdir / f"in.{code}_kc{kc:g}{'_check' if check else ''}"
    if not deck.exists():
        text = (liggghts_deck(kc, check) if code == "liggghts"
                else lammps_deck(kc, check, classic=(code == "lammps_hh")))
        deck.write_text(text)
    exe = [PEER_BIN[code], "-in", str(deck), "-var", "data", str(scene["data"]),
           "-var", "steps", str(steps), "-log", "none"]
    if cores > 1:
        exe = ["mpirun", "-np", str(cores), "--bind-to", "core", *exe]
    env = dict(os.environ, **MPI_ENV)
    t0 = time.perf_counter()
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(exe, capture_output=True, text=True, env=env, timeout=timeout, cwd=workdir)
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter() - t0
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)  # all ranks + mpirun
    out = p.stdout + p.stderr
    m = _LOOP.search(out)
    if p.returncode != 0 or m is None:
        tail = "\n".join(out.splitlines()[-25:])
        raise RuntimeError(f"{code} failed (rc {p.returncode}): {' '.join(exe)}\n{tail}")
    loop, atoms = float(m.group(1)), int(m.group(4))
    res = {"loop_s": loop, "wall_s": wall, "cpu_s": cpu, "atoms_end": atoms}
    # last thermo row
    lines = out[:m.start()].splitlines()
    hdr = max(i for i, ln in enumerate(lines) if ln.split()[:1] == ["Step"])
    cols = [c[2:] if c.startswith("c_") else c for c in lines[hdr].split()]  # LIGGGHTS drops c_
    rows = [ln.split() for ln in lines[hdr + 1:] if ln.split() and _isnum(ln.split()[0])]
    last = dict(zip(cols, map(float, rows[-1])))
    res["ke_trans"] = last.get("KinEng", np.nan)
    res["ke_rot"] = last.get("rke", np.nan)
    res["sum_contacts"] = last.get("sumc", np.nan)
    return res


def _isnum(s):
    try:
        float(s)
        return True
    except ValueError:
        return False


def run_ours(cores, scene, kc, steps) -> dict:
    kind = scene["kind"]
    state = make_state(scene["x"], scene["radius"], kind=kind, density=RHO, velocity=scene["v"],
                       angular_velocity=scene["w"])
    sim = Simulation(state, scene["lo"], scene["hi"], Material(cohesion=kc), dt=params.DT,
                     skin=SKIN, n_threads=cores)
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(steps)
    loop, cpu = time.perf_counter() - t0, time.process_time() - c0
    c = sim.contacts()
    jf = np.asarray(c["j_frozen"], bool)
    m = sim.mass[: sim.n_free]
    ke_t = 0.5 * float(np.sum(m * np.sum(sim.v**2, axis=1)))
    ke_r = 0.5 * float(np.sum(0.4 * m * sim.radius**2 * np.sum(sim.w**2, axis=1)))
    return {"loop_s": loop, "cpu_s": cpu, "atoms_end": sim.n_inside + int((kind == FROZEN).sum()),
            "ke_trans": ke_t, "ke_rot": ke_r,
            "sum_contacts": float(2 * np.count_nonzero(~jf) + np.count_nonzero(jf)),
            "rebuilds": sim.rebuilds}


def warm_up():
    """Compile the engine (1 and 2 threads) on a tiny scene, so no timed run pays for it."""
    st, lo, hi = settling_pack(500)
    for t in (1, 2):
        Simulation(st, lo, hi, Material(cohesion=1.0), skin=SKIN, n_threads=t).run(20)


# ---------------------------------------------------------------------------------- main
def cases(args):
    for n in args.n:
        for scene in args.scene:
            for kc in args.kc:
                codes = [c for c in args.codes if c in ("ours", "liggghts") or kc == 0]
                yield n, scene, kc, codes


def default_steps(n):
    """~10-15 s per 1-core run at ~3e6 particle-steps/s."""
    return int(max(200, min(3000, round(3e7 / n / 100) * 100)))


def machine_line():
    load = os.getloadavg()
    cpu = platform.processor() or platform.machine()
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.startswith("model name"):
                cpu = ln.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{platform.node()}, {cpu}, {os.cpu_count()} cores, load average "
            f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


def check(args, workdir):
    """Same steps at 1 core for every code: KE and mean contact number of the free particles."""
    print("| N | scene | k_c [kJ/m3] | code | steps | KE trans [J] | KE rot [J] | contacts/particle "
          "| rel. to ours (KE, Z) | loop [s] |")
    print("|---" * 10 + "|")
    for n, scene_name, kc, codes in cases(args):
        scene = build_scene(n, scene_name, workdir, args.settle, max(args.cores))
        nfree = int((scene["kind"] == FREE).sum())
        steps = args.steps or default_steps(n)
        ref = None
        for code in codes:
            r = (run_ours(1, scene, kc, steps) if code == "ours"
                 else run_peer(code, 1, scene, kc, steps, workdir, check=True))
            z = r["sum_contacts"] / nfree
            if ref is None:
                ref = (r["ke_trans"] + r["ke_rot"], z)
            rel = f"{(r['ke_trans'] + r['ke_rot']) / ref[0] - 1:+.2%}, {z / ref[1] - 1:+.2%}" \
                if ref[1] > 0 else f"{(r['ke_trans'] + r['ke_rot']) / ref[0] - 1:+.2%}, -"
            print(f"| {nfree} | {scene_name} | {params.kc_to_kj(kc):g} | {code} | {steps} | {r['ke_trans']:.4e} "
                  f"| {r['ke_rot']:.4e} | {z:.4f} | {rel} | {r['loop_s']:.2f} |", flush=True)


def bench(args, workdir):
    results = []
    stamp = dt.datetime.now().strftime("%Y%m%dT%H%M%S")
    for n, scene_name, kc, codes in cases(args):
        scene = build_scene(n, scene_name, workdir, args.settle, max(args.cores))
        nfree = int((scene["kind"] == FREE).sum())
        steps = args.steps or default_steps(n)
        rates = {(c, k): [] for c in codes for k in args.cores}
        cpu_rates = {(c, k): [] for c in codes for k in args.cores}
        # CPU time of the peers' setup (start-up, read_data, first neighbour build and forces),
        # measured with a 0-step run and subtracted from each run's CPU time
        setup_cpu = {(c, k): (0.0 if c == "ours" else statistics.median(
            run_peer(c, k, scene, kc, 0, workdir)["cpu_s"] for _ in range(2)))
            for c in codes for k in args.cores}
        print(f"# case N = {nfree} {scene_name} k_c = {params.kc_to_kj(kc):g} kJ/m3, {steps} steps, "
              f"{machine_line()}", flush=True)
        for rep in range(args.repeats):
            # alternate: rotate the code order each repeat, cores alternate inside
            order = codes[rep % len(codes):] + codes[: rep % len(codes)]
            for k in (args.cores if rep % 2 == 0 else args.cores[::-1]):
                for code in order:
                    r = (run_ours(k, scene, kc, steps) if code == "ours"
                         else run_peer(code, k, scene, kc, steps, workdir))
                    rate = nfree * steps / r["loop_s"]
                    cpu_rate = nfree * steps / max(r["cpu_s"] - setup_cpu[(code, k)], 1e-9)
                    rates[(code, k)].append(rate)
                    cpu_rates[(code, k)].append(cpu_rate)
                    print(f"#   rep {rep} {code:9s} {k} core(s): {r['loop_s']:.2f} s  "
                          f"{rate:.3e} p-steps/s  ({cpu_rate:.3e} per CPU-s)  "
                          f"load {os.getloadavg()[0]:.2f}", flush=True)
        med = {f"{c}@{k}": statistics.median(v) for (c, k), v in rates.items()}
        results.append({"n": nfree, "scene": scene_name, "kc": kc, "steps": steps,
                        "median": med, "all": {f"{c}@{k}": v for (c, k), v in rates.items()},
                        "median_cpu": {f"{c}@{k}": statistics.median(v) for (c, k), v in cpu_rates.items()},
                        "setup_cpu_s": {f"{c}@{k}": v for (c, k), v in setup_cpu.items()},
                        "machine": machine_line(), "date": dt.datetime.now().isoformat(timespec="minutes")})
        (workdir / f"results_{stamp}.json").write_text(json.dumps(results, indent=1))
        summarize(results, sorted(args.cores))
    return results


def summarize(results, cores):
    print("\n| N free | scene | k_c [kJ/m3] | code | " + " | ".join(f"{k} core [p-steps/s]" for k in cores)
          + " | 2/1 scaling | ours / this code (per core count) |")
    print("|---" * (6 + len(cores)) + "|")
    for r in results:
        med = r["median"]
        codes = sorted({key.split("@")[0] for key in med}, key=CODES.index)
        for c in codes:
            vals = [med.get(f"{c}@{k}", np.nan) for k in cores]
            sc = vals[-1] / vals[0] if len(vals) > 1 else np.nan
            ratio = ("" if c == "ours" else ", ".join(
                f"{med.get(f'ours@{k}', np.nan) / med[f'{c}@{k}']:.2f}x @{k}" for k in cores))
            print(f"| {r['n']} | {r['scene']} | {params.kc_to_kj(r['kc']):g} | {c} | "
                  + " | ".join(f"{v:.3e}" for v in vals) + f" | {sc:.2f} | {ratio} |")
    print("\nPer CPU-second (CPU time of all ranks/threads, peers' setup subtracted; robust to a "
          "loaded machine, not a wall-clock rate):")
    print("| N free | scene | k_c [kJ/m3] | code | " + " | ".join(f"{k} core [p-steps/CPU-s]" for k in cores)
          + " | ours / this code |")
    print("|---" * (5 + len(cores)) + "|")
    for r in results:
        med = r.get("median_cpu", {})
        codes = sorted({key.split("@")[0] for key in med}, key=CODES.index)
        for c in codes:
            vals = [med.get(f"{c}@{k}", np.nan) for k in cores]
            ratio = ("" if c == "ours" else ", ".join(
                f"{med.get(f'ours@{k}', np.nan) / med[f'{c}@{k}']:.2f}x @{k}" for k in cores))
            print(f"| {r['n']} | {r['scene']} | {params.kc_to_kj(r['kc']):g} | {c} | "
                  + " | ".join(f"{v:.3e}" for v in vals) + f" | {ratio} |")
    # goals
    print("\nGoals (issue 5), wall-clock medians:")
    for r in results:
        med = r["median"]
        for k in cores:
            peers = {c: v for key, v in med.items() for c in [key.split("@")[0]]
                     if c != "ours" and key.endswith(f"@{k}")}
            if peers and f"ours@{k}" in med:
                best = max(peers, key=peers.get)
                print(f"  N={r['n']} {r['scene']} k_c={params.kc_to_kj(r['kc']):g}: ours / fastest peer ({best}) "
                      f"at {k} core(s) = {med[f'ours@{k}'] / peers[best]:.2f} (goal >= 1.5 for dense 50k)")
        if "ours@1" in med and "ours@2" in med:
            print(f"  N={r['n']} {r['scene']} k_c={params.kc_to_kj(r['kc']):g}: our thread scaling 1->2 = "
                  f"{med['ours@2'] / med['ours@1']:.2f} (goal >= 1.8)")
    by = {}
    for r in results:
        by.setdefault((r["scene"], r["kc"]), []).append(r)
    for (scene, kc), rs in by.items():
        rs = sorted(rs, key=lambda r: r["n"])
        if len(rs) > 1:
            for k in cores:
                if all(f"ours@{k}" in r["median"] for r in rs):
                    base = rs[0]["median"][f"ours@{k}"]
                    s = ", ".join(f"N={r['n']}: {base / r['median'][f'ours@{k}']:.2f}" for r in rs)
                    print(f"  cost per particle-step relative to N={rs[0]['n']} ({scene}, k_c={params.kc_to_kj(kc):g}, "
                          f"{k} core(s)): {s} (goal within 0.8-1.2)")
    print(flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[10_000, 50_000, 200_000],
                    help="target free particles (the FCC block rounds it)")
    ap.add_argument("--scene", nargs="+", default=["dense", "falling"], choices=["dense", "falling"])
    ap.add_argument("--kc", type=float, nargs="+", default=[0.0, KC_SJKR], help="[J m-3]")
    ap.add_argument("--codes", nargs="+", default=["ours", "liggghts", "lammps"], choices=CODES)
    ap.add_argument("--cores", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=0, help="0: ~10-15 s per run (3e7 / N)")
    ap.add_argument("--settle", type=int, default=0,
                    help="settling steps of the dense bed; 0: 6000 x sqrt(L / 20 d) (10k: 6100, "
                         "50k: 7900, 200k: 10000; KE then ~1e-2 m g d per particle at 10k)")
    ap.add_argument("--workdir", default="/tmp/tpmsflow_compare_peers")
    ap.add_argument("--check", action="store_true",
                    help="physics check instead of timing: same steps, 1 core, KE and contacts")
    ap.add_argument("--no-install", action="store_true")
    ap.add_argument("--prepare", action="store_true", help="only build (and cache) the scenes")
    args = ap.parse_args(argv)
    workdir = Path(args.workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    if any(c != "ours" for c in args.codes):
        paths = ensure_peers(install=not args.no_install)
        missing = [e for e, p in paths.items() if p is None]
        if missing:
            sys.exit(f"missing executables: {missing}")
    print(f"# compare_peers {dt.datetime.now().isoformat(timespec='minutes')} on {machine_line()}")
    print("# scene (identical for every code, one data file): free spheres in a frozen-sphere box "
          "(floor + 4 side walls, spacing d, open top; no plane walls), open box with 5 d margin; "
          "peers: walls = group frozen with fix freeze, not integrated, type 2-2 pairs excluded; "
          f"skin {SKIN:.3g} m = 0.15 d, dt = 1e-6 s, the study's material")
    warm_up()
    if args.prepare:
        for n, scene_name, kc, codes in cases(args):
            if kc == args.kc[0]:
                build_scene(n, scene_name, workdir, args.settle, max(args.cores))
        return
    if args.check:
        check(args, workdir)
    else:
        bench(args, workdir)


if __name__ == "__main__":
    main()
