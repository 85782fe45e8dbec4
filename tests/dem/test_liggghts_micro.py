"""Two-body contacts against LIGGGHTS 3.8.0: the 32 decks at the study's step, replayed.

``tests/data/liggghts_micro.csv`` holds what LIGGGHTS-PUBLIC 3.8.0 (``pair_style gran model
hertz tangential history cohesion sjkr``, the study's model) computed for two-sphere scenes
at Δt = 1 µs: head-on impacts with and without SJKR cohesion (bounce or stick), a pair
released just in contact settling to the cohesive equilibrium, oblique impacts of a free
sphere on a frozen one, a sphere resting on a frozen one under gravity (provenance, units
and the definition of every column: ``tests/data/README.md``). Each deck in
``tests/data/liggghts_micro_inputs/`` is read here, its scene built for the tpmsflow engine
in SI units and run with the deck's steps and output frames; the frames are reduced to the
same numbers by the same definitions, which must agree with LIGGGHTS' to 1e-12 relative
(overlaps: or 1e-14 d absolute, see :func:`scales`). Today they agree to 1e-15 ... 1e-13,
the smallest resting overlaps to 4e-13 ... 9e-13 of themselves, except the three knife-edge
cases below.

Knife-edge cases: in the three head-on decks at v = 0.01 m/s the initial gap of 0.55 µm
closes after exactly 55 steps, so at step 55 the overlap is zero up to rounding. Rounding
differs between LIGGGHTS' µm and our m, and our overlap at step 55 comes out +1e-13 µm
(LIGGGHTS': not positive): our contact starts one step earlier. That one step at a 1e-19 m
overlap adds a damping impulse gamma_n(delta) v dt with gamma_n ~ delta^(1/4), a relative
change of the velocities of p = gamma_n dt / m* ~ 3e-5, which the rest of the contact carries.
For these cases the test asserts exactly that: the contact starts one step earlier at an
overlap below 1e-12 µm, every other integer (last contact step, step of the peak, stuck or
separated) is LIGGGHTS', and the continuous numbers agree to 10 p instead of 1e-12.
"""

from __future__ import annotations

import csv
import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state

DATA = Path(__file__).resolve().parent.parent / "data"
TABLE = DATA / "liggghts_micro.csv"
DECKS = DATA / "liggghts_micro_inputs"

# LIGGGHTS "units micro" to SI: length um, time us, mass pg; velocity m/s (um/us), pressure
# and energy density kPa = kJ m-3, density pg/um^3 = 1e3 kg m-3, acceleration um/us^2
UM = 1e-6
US = 1e-6
KPA = 1e3
RHO_MICRO = 1e3
ACC_MICRO = 1e6
OMEGA_MICRO = 1e6  # rad/us -> rad/s

RTOL = 1e-12
#: velocity scale [m/s] of the decks that start at rest (absolute floor of velocity checks)
V_REST = 0.01
#: the head-on decks whose contact starts one step earlier here (module docstring)
KNIFE_EDGE = ("b_headon_coh10_v0.01_dt1.0", "b_headon_coh35_v0.01_dt1.0",
              "b_headon_coh45_v0.01_dt1.0")
#: the deck's pair style, the only one this replay knows (rolling friction coefficient 0)
PAIR_STYLE = "gran model hertz tangential history cohesion sjkr rolling_friction cdt"


# ----------------------------------------------------------------------------- the table
def read_table(path=TABLE):
    """Rows of the LIGGGHTS table as dicts: '' -> None, 'true'/'false' -> bool, 'a b c' -> a
    vector, numbers as float (ints kept as int)."""
    lines = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    rows = []
    for raw in csv.DictReader(lines):
        row = {}
        for k, v in raw.items():
            if k in ("name", "family", "deck"):
                row[k] = v
            elif v == "":
                row[k] = None
            elif v in ("true", "false"):
                row[k] = v == "true"
            elif " " in v:
                row[k] = np.array([float(x) for x in v.split()])
            else:
                row[k] = int(v) if v.lstrip("-").isdigit() else float(v)
        rows.append(row)
    return rows


ROWS = {r["name"]: r for r in read_table()}


# ----------------------------------------------------------------------------- the deck
@dataclass
class Deck:
    """What a micro-case deck sets up, in its own (micro) units."""
    box: tuple = None  # (lo, hi) of the box block [um]
    skin: float = None  # [um]
    props: dict = field(default_factory=dict)  # property/global key -> values
    atoms: dict = field(default_factory=dict)  # id -> dict(type, pos, d, rho, vel)
    groups: dict = field(default_factory=dict)  # name -> atom ids
    frozen: set = field(default_factory=set)
    integrated: set = field(default_factory=set)
    gravity: np.ndarray = None  # [um us-2], None without
    dt: float = None  # [us]
    runs: list = field(default_factory=list)  # (dump interval, steps) per run


def parse_deck(path) -> Deck:
    """Read a micro-case deck; any command not in this small set is refused (so a changed
    deck cannot be replayed as something else)."""
    dk = Deck()
    dump_every = None
    for raw in Path(path).read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        w = shlex.split(line)
        cmd = w[0]
        if cmd == "units":
            assert w[1] == "micro", line
        elif cmd == "boundary":
            assert w[1:] == ["f", "f", "f"], line
        elif cmd in ("atom_style", "atom_modify", "newton", "communicate", "create_box",
                     "neigh_modify", "pair_coeff", "thermo", "thermo_modify", "dump_modify"):
            pass  # no bearing on the two-body physics
        elif cmd == "region":
            assert w[1:3] == ["box", "block"] and w[-2:] == ["units", "box"], line
            v = [float(x) for x in w[3:9]]
            dk.box = ((v[0], v[2], v[4]), (v[1], v[3], v[5]))
        elif cmd == "neighbor":
            dk.skin = float(w[1])
        elif cmd == "fix" and w[3] == "property/global":
            kind = w[5]
            n = 2 if kind == "peratomtype" else 4
            start = 6 if kind == "peratomtype" else 7
            dk.props[w[4]] = [float(x) for x in w[start:start + n]]
        elif cmd == "pair_style":
            assert " ".join(w[1:]) == PAIR_STYLE, line
        elif cmd == "create_atoms":
            assert w[2] == "single" and w[-2:] == ["units", "box"], line
            dk.atoms[len(dk.atoms) + 1] = {"type": int(w[1]),
                                           "pos": np.array([float(x) for x in w[3:6]]),
                                           "vel": np.zeros(3)}
        elif cmd == "set":
            assert w[1] == "atom" and w[3] == "diameter" and w[5] == "density", line
            dk.atoms[int(w[2])].update(d=float(w[4]), rho=float(w[6]))
        elif cmd == "group":
            assert w[2] == "id", line
            dk.groups[w[1]] = [int(x) for x in w[3:]]
        elif cmd == "velocity":
            assert w[2] == "set" and w[-2:] == ["units", "box"], line
            for i in dk.groups[w[1]]:
                dk.atoms[i]["vel"] = np.array([float(x) for x in w[3:6]])
        elif cmd == "fix" and w[3] == "freeze":
            dk.frozen |= set(dk.groups[w[2]])
        elif cmd == "fix" and w[3] == "nve/sphere":
            dk.integrated |= set(dk.groups[w[2]])
        elif cmd == "fix" and w[3] == "gravity":
            assert w[2] == "all" and w[5] == "vector", line
            vec = np.array([float(x) for x in w[6:9]])
            dk.gravity = float(w[4]) * vec / np.linalg.norm(vec)
        elif cmd == "timestep":
            dk.dt = float(w[1])
        elif cmd == "dump":
            dump_every = int(w[4])
        elif cmd == "undump":
            dump_every = None
        elif cmd == "run":
            assert dump_every is not None, f"{path}: a run without a dump"
            dk.runs.append((dump_every, int(w[1])))
        else:
            raise ValueError(f"{path}: command not known to this replay: {line}")
    # every atom is either integrated or frozen (and frozen ones sit still)
    assert dk.frozen.isdisjoint(dk.integrated) and dk.frozen | dk.integrated == set(dk.atoms)
    assert all(not np.any(dk.atoms[i]["vel"]) for i in dk.frozen)
    return dk


def material(dk: Deck) -> Material:
    """The deck's material (the same for both atom types: checked) as the engine's."""
    p = dk.props
    for key, vals in p.items():
        assert len(set(vals)) == 1, f"{key} differs between types: {vals}"
    assert p["coefficientRollingFriction"][0] == 0.0  # no rolling model in the engine
    return Material(young=p["youngsModulus"][0] * KPA, poisson=p["poissonsRatio"][0],
                    restitution=p["coefficientRestitution"][0],
                    friction=p["coefficientFriction"][0],
                    cohesion=p["cohesionEnergyDensity"][0] * KPA)


# ----------------------------------------------------------------------------- the replay
def frame(sim, dk):
    """One output frame, as LIGGGHTS dumps it at the end of a step: id -> (x [um],
    v [m/s], omega [rad/us]) of every atom (frozen ones from the deck)."""
    out = {i: (dk.atoms[i]["pos"], np.zeros(3), np.zeros(3)) for i in dk.frozen}
    for row, pid in enumerate(sim.pid):
        out[int(pid)] = (sim.x[row] / UM, sim.v[row].copy(), sim.w[row] / OMEGA_MICRO)
    return sim.step, out


def resetup(sim):
    """What LAMMPS/LIGGGHTS do at the start of every ``run`` (Verlet::setup): one force
    evaluation from the current positions and the full-step velocities v(n), with the shear
    history not advanced. The engine's own force evaluation does it here; it also advances a
    tangential spring by v_t dt, which these decks do not have at a run boundary (head-on and
    vertical pairs: v_t is rounding, the springs below 1e-30 m, 1e-25 d): checked."""
    def springs():
        return max(np.abs(sim.histf).max(initial=0.0), np.abs(sim.histw).max(initial=0.0))
    assert springs() < 1e-30
    sim._forces()
    assert springs() < 1e-30


def replay(dk: Deck):
    """The deck's scene in the engine (SI), run with its steps; the frames it would dump."""
    ids = sorted(dk.atoms)
    at = [dk.atoms[i] for i in ids]
    assert len({a["d"] for a in at}) == 1 and len({a["rho"] for a in at}) == 1
    st = make_state(np.array([a["pos"] for a in at]) * UM, 0.5 * at[0]["d"] * UM,
                    kind=[FROZEN if i in dk.frozen else FREE for i in ids],
                    density=at[0]["rho"] * RHO_MICRO,
                    velocity=np.array([a["vel"] for a in at]), ids=ids)
    g = (0.0, 0.0, 0.0) if dk.gravity is None else dk.gravity * ACC_MICRO
    sim = Simulation(st, np.array(dk.box[0]) * UM, np.array(dk.box[1]) * UM, material(dk),
                     dt=dk.dt * US, gravity=g, skin=dk.skin * UM, n_threads=1)
    frames = [frame(sim, dk)]
    for k, (every, nsteps) in enumerate(dk.runs):
        if k:
            resetup(sim)
        assert sim.step % every == 0  # LAMMPS dumps on multiples of the interval
        sim.run(nsteps, callback=lambda s: frames.append(frame(s, dk)), every=every)
    assert sim.n_inside == len(dk.integrated)
    return frames


# ----------------------------------------------------------------------------- the numbers
def reduce_frames(frames, dk: Deck, row) -> dict:
    """The table's numbers from a list of frames (definitions: tests/data/README.md).

    The pair is atom 1 and atom 2; n points from 1 to 2; overlap delta = R1 + R2 - |x2 - x1|
    [um] in every frame; "in contact" means delta > 0 in a frame.
    """
    steps = np.array([s for s, _ in frames])
    x1 = np.array([f[1][0] for _, f in frames])
    x2 = np.array([f[2][0] for _, f in frames])
    radii = 0.5 * (dk.atoms[1]["d"] + dk.atoms[2]["d"])
    delta = radii - np.linalg.norm(x2 - x1, axis=1)
    touch = delta > 0
    out = {"contact_steps": int(touch.sum()), "_delta": delta, "_steps": steps}
    if touch.any():
        on = np.flatnonzero(touch)
        out["first_contact_step"] = int(steps[on[0]])
        out["last_contact_step"] = int(steps[on[-1]])
        k = int(np.argmax(delta))
        out["peak_overlap_um"] = float(delta[k])
        out["step_of_peak"] = int(steps[k])
        if 0 < on[0] and on[-1] < len(steps) - 1:
            # zero crossings of delta, linear between the frames either side of each
            t = steps * dk.dt
            a, b = on[0] - 1, on[0]
            t_on = t[a] + (t[b] - t[a]) * (-delta[a]) / (delta[b] - delta[a])
            a, b = on[-1], on[-1] + 1
            t_off = t[a] + (t[b] - t[a]) * (-delta[a]) / (delta[b] - delta[a])
            out["contact_duration_interp_us"] = float(t_off - t_on)
    last = frames[-1][1]
    n = (last[2][0] - last[1][0]) / np.linalg.norm(last[2][0] - last[1][0])
    vrel = last[2][1] - last[1][1]
    out["final_overlap_um"] = float(delta[-1])
    out["final_vrel"] = vrel
    out["final_vn_rel"] = float(vrel @ n)
    out["separated"] = bool(delta[-1] <= 0)
    out["stuck"] = not out["separated"]
    if row["v_approach"]:
        out["e_eff"] = out["final_vn_rel"] / row["v_approach"]
    # the free atom of a free-frozen pair
    free = sorted(dk.integrated)
    if len(free) == 1:
        xf, vf, wf = last[free[0]]
        out["v_out"], out["omega_out"], out["x_out"] = vf, wf, xf
        out["final_xyz_free"] = xf
        v_in = dk.atoms[free[0]]["vel"]
        if v_in[0]:
            out["en_lab_x"] = float(vf[0] / -v_in[0])
        # y velocity of the free sphere's surface point facing the frozen one (-R x)
        out["contact_point_slip_y_end"] = float(vf[1] - 0.5 * dk.atoms[free[0]]["d"] * wf[2])
    # resting pairs: the overlap over the last 10 % of the frames
    tail = delta[-max(1, len(delta) // 10):]
    out["delta_eq_liggghts_um"] = float(tail.mean())
    out["delta_eq_tail_std_um"] = float(tail.std())
    return out


def scales(dk: Deck, row) -> dict:
    """Absolute floor of each column's tolerance (it is RTOL x max(|LIGGGHTS|, floor)): the
    size of the quantity where LIGGGHTS' value is zero or a residual (a pair at rest, a
    vector component that stays 0), and d/100 for overlaps: delta = R1 + R2 - |x2 - x1| keeps
    the absolute precision of the positions, not a relative one (at delta = 0.008 um, the
    resting pair of e_ontop_coh0, the two codes differ by 9e-13 of delta, 2e-16 of d).
    Durations and ratios are compared relative to themselves."""
    v0 = np.linalg.norm(dk.atoms[1]["vel"] - dk.atoms[2]["vel"])
    v = v0 if v0 > 0 else V_REST
    d = dk.atoms[2]["d"]
    ovl = 0.01 * d
    return {"final_vn_rel": v, "final_vrel": v, "v_out": v, "contact_point_slip_y_end": v,
            "omega_out": v / (0.5 * d), "x_out": d, "final_xyz_free": d,
            "peak_overlap_um": ovl, "final_overlap_um": ovl, "delta_eq_liggghts_um": ovl,
            "delta_eq_tail_std_um": ovl}


INTEGER_COLUMNS = ("contact_steps", "first_contact_step", "last_contact_step", "step_of_peak",
                   "stuck", "separated")
REAL_COLUMNS = ("peak_overlap_um", "contact_duration_interp_us", "final_overlap_um",
                "final_vn_rel", "final_vrel", "e_eff", "v_out", "omega_out", "x_out",
                "en_lab_x", "contact_point_slip_y_end", "delta_eq_liggghts_um",
                "delta_eq_tail_std_um", "final_xyz_free")


def compare_reals(ours, row, floor, rtol, skip=()):
    """Every real column LIGGGHTS filled, to rtol x max(|LIGGGHTS|, floor); returns the
    worst ratio error / allowed and the number of columns compared."""
    worst, count = 0.0, 0
    for col in REAL_COLUMNS:
        ref = row[col]
        if ref is None or col in skip:
            continue
        got = ours[col]
        err = float(np.linalg.norm(np.asarray(got, float) - np.asarray(ref, float)))
        allowed = rtol * max(float(np.linalg.norm(ref)), floor.get(col, 0.0))
        assert allowed > 0, col
        assert err <= allowed, (f"{row['name']} {col}: tpmsflow {got}, LIGGGHTS {ref} "
                                f"(error {err:.3e}, allowed {allowed:.3e})")
        worst, count = max(worst, err / allowed), count + 1
    return worst, count


@pytest.fixture(scope="module")
def replays():
    """Each deck replayed once for the whole module (the replays are independent)."""
    cache = {}

    def get(name):
        if name not in cache:
            row = ROWS[name]
            dk = parse_deck(DECKS / row["deck"])
            assert dk.dt == 1.0
            cache[name] = (dk, reduce_frames(replay(dk), dk, row))
        return cache[name]
    return get


def test_table_holds_the_32_decks_at_the_study_step():
    assert len(ROWS) == 32
    assert {r["family"] for r in ROWS.values()} == set("abcde")
    assert sorted(p.name for p in DECKS.glob("*.in")) == sorted(r["deck"] for r in ROWS.values())
    assert set(KNIFE_EDGE) <= set(ROWS)


@pytest.mark.parametrize("name", [n for n in sorted(ROWS) if n not in KNIFE_EDGE])
def test_two_body_case_matches_liggghts(name, replays):
    dk, ours = replays(name)
    row = ROWS[name]
    for col in INTEGER_COLUMNS:
        if row[col] is not None:
            assert ours[col] == row[col], f"{name} {col}: tpmsflow {ours[col]}, LIGGGHTS {row[col]}"
    worst, count = compare_reals(ours, row, scales(dk, row), RTOL)
    assert count >= 3, f"{name}: only {count} real columns compared"


@pytest.mark.parametrize("name", KNIFE_EDGE)
def test_knife_edge_case_starts_one_step_early_and_otherwise_matches(name, replays):
    """See the module docstring: the contact starts one step early at an overlap below
    1e-12 um; the rest agrees to 10 p, p = gamma_n(delta) dt / m* the relative velocity change
    of that step's damping impulse (closed form from the deck's material)."""
    dk, ours = replays(name)
    row = ROWS[name]
    assert ours["first_contact_step"] == row["first_contact_step"] - 1
    assert ours["contact_steps"] == row["contact_steps"] + 1
    k = int(np.flatnonzero(ours["_steps"] == ours["first_contact_step"])[0])
    d_extra = ours["_delta"][k]
    assert 0 < d_extra < 1e-12  # [um]: the gap is zero to rounding at that step
    for col in ("last_contact_step", "step_of_peak", "stuck", "separated"):
        if row[col] is not None:
            assert ours[col] == row[col], f"{name} {col}: tpmsflow {ours[col]}, LIGGGHTS {row[col]}"
    # p from the law's damping coefficient at the extra step's overlap (SI)
    mat = material(dk)
    r = 0.5 * dk.atoms[1]["d"] * UM
    m = dk.atoms[1]["rho"] * RHO_MICRO * 4.0 / 3.0 * math.pi * r**3
    m_eff, r_eff = m / 2, r / 2
    e_star = mat.young / (2 * (1 - mat.poisson**2))
    beta = math.log(mat.restitution) / math.hypot(math.log(mat.restitution), math.pi)
    s_n = 2 * e_star * math.sqrt(r_eff * d_extra * UM)
    gamma_n = -2 * math.sqrt(5 / 6) * beta * math.sqrt(s_n * m_eff)
    p = gamma_n * dk.dt * US / m_eff
    assert 1e-5 < p < 1e-4
    worst, count = compare_reals(ours, row, scales(dk, row), 10 * p)
    assert count >= 4
