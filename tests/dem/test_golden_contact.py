"""Golden values of one contact: the engine's contact law against an independent calculation.

The engine evaluates a pair with :func:`tpmsflow.dem.contact.pair_force` (inlined into the
SIMD batch kernel :func:`tpmsflow.dem.forces._batch_law`), from the coefficients of
:func:`tpmsflow.dem.contact.pair_coefficients`. Here each configuration is computed a second
time from the physics alone (``docs/model.md`` §3), in plain NumPy vector algebra written
differently from the engine's scalar code: the effective radius, mass and moduli from their
definitions, the contact-point velocities from rigid-body kinematics, the SJKR area from the
radius of the intersection circle (not the engine's product formula), the Coulomb cap and the
torques with ``np.cross``. Both must agree to 1e-12 relative (the engine's arithmetic differs
only in rounding and FMA contraction).

The configurations are chosen so that each covers one branch of the law, and the reference
asserts that it does (a sticking case that stopped sticking would no longer test the damping
term): free-free oblique with spin (stick), free-frozen (m* = m_free), cohesive with unequal
radii and materials, cohesive and sliding on the Coulomb limit, and a separating contact whose
damping makes the normal force attractive (sticking under the cap mu |F_n|).
"""

import math

import numpy as np
import pytest

from tpmsflow.dem import Material
from tpmsflow.dem.contact import (P_GN, P_GSTAR, P_GT, P_KC, P_MU, P_YSTAR, pair_coefficients,
                                  pair_force)
from tpmsflow.dem.forces import N_SCRATCH, _batch_law
from tpmsflow.dem.integrate import kick_factors
from tpmsflow.dem.constants import BATCH

pytestmark = pytest.mark.nojit_ok

RTOL = 1e-12
DT = 1e-6  # the study's time step [s]
RHO = 7980.0  # [kg m-3]


# ----------------------------------------------------------------------------- reference
def reference(c):
    """Force, torques, spring, overlap and regime of configuration ``c`` from the physics.

    ``c``: dict with ri, rj [m], mat_i, mat_j (:class:`Material`), frozen (bool), n (unit
    vector from j to i), delta [m], vi, vj [m s-1], wi, wj [rad s-1], h0 (spring before the
    step) [m]. Returns a dict with F (force on i) [N], Fj (on j) [N], tau_i, tau_j [N m], h
    (spring after the step) [m], delta [m], fn (signed normal force incl. cohesion) [N],
    fn_hd (Hertz + damping only) [N], slide (bool).
    """
    mi_, mj_ = c["mat_i"], c["mat_j"]
    ri, rj = c["ri"], c["rj"]
    n = np.asarray(c["n"], float)
    n = n / np.linalg.norm(n)
    delta = c["delta"]
    r = ri + rj - delta
    m_i = RHO * 4.0 / 3.0 * math.pi * ri**3
    m_j = RHO * 4.0 / 3.0 * math.pi * rj**3
    # effective values (a frozen partner is infinitely heavy)
    r_eff = 1.0 / (1.0 / ri + 1.0 / rj)
    m_eff = m_i if c["frozen"] else 1.0 / (1.0 / m_i + 1.0 / m_j)
    e_eff = 1.0 / ((1 - mi_.poisson**2) / mi_.young + (1 - mj_.poisson**2) / mj_.young)
    g_eff = 1.0 / (2 * (2 - mi_.poisson) * (1 + mi_.poisson) / mi_.young
                   + 2 * (2 - mj_.poisson) * (1 + mj_.poisson) / mj_.young)
    # the test's materials share e, mu, k_c (mixing rules of unlike kinds are not physics)
    assert (mi_.restitution, mi_.friction, mi_.cohesion) == (
        mj_.restitution, mj_.friction, mj_.cohesion)
    e, mu, kc = mi_.restitution, mi_.friction, mi_.cohesion
    # Hertz-Mindlin stiffnesses and the damping of LIGGGHTS' hertz model
    a_hertz = math.sqrt(r_eff * delta)  # radius of the Hertz contact circle [m]
    s_n = 2.0 * e_eff * a_hertz
    s_t = 8.0 * g_eff * a_hertz
    k_n = 4.0 / 3.0 * e_eff * a_hertz
    k_t = s_t
    beta = math.log(e) / math.hypot(math.log(e), math.pi)
    gamma_n = -2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(s_n * m_eff)
    gamma_t = -2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(s_t * m_eff)
    # velocities of the material points at the contact (lever arms R - delta/2)
    vi, vj = np.asarray(c["vi"], float), np.asarray(c["vj"], float)
    wi, wj = np.asarray(c["wi"], float), np.asarray(c["wj"], float)
    c_i, c_j = ri - delta / 2, rj - delta / 2
    u_i = vi + np.cross(wi, -c_i * n)
    u_j = vj + np.cross(wj, c_j * n)
    u = u_i - u_j
    v_n = float(np.dot(vi - vj, n))
    v_t = u - np.dot(u, n) * n
    # normal force: Hertz + viscous damping, no clamp
    fn_hd = k_n * delta - gamma_n * v_n
    # tangential spring: integrate, rotate into the tangent plane, Coulomb cap (cohesion
    # excluded from the limit)
    h = np.asarray(c["h0"], float) + v_t * DT
    h = h - np.dot(h, n) * n
    limit = mu * abs(fn_hd)
    h_trial = h
    slide = k_t * np.linalg.norm(h) > limit
    if slide:
        h = h * (limit / (k_t * np.linalg.norm(h)))
        f_t = -k_t * h
    else:
        f_t = -k_t * h - gamma_t * v_t
    # SJKR: k_c times the area of the circle where the spheres intersect, radius a_c
    x_i = (r**2 + ri**2 - rj**2) / (2.0 * r)  # distance from i's centre to that circle
    area = math.pi * (ri**2 - x_i**2)
    fn = fn_hd - kc * area
    force = fn * n + f_t
    return {"F": force, "Fj": -force, "tau_i": np.cross(-c_i * n, f_t),
            "tau_j": np.cross(c_j * n, -f_t), "h": h, "delta": delta, "fn": fn,
            "fn_hd": fn_hd, "f_hertz": k_n * delta, "h_trial": h_trial, "slide": bool(slide),
            "k_t": k_t, "limit": limit}


# ----------------------------------------------------------------------------- configurations
STUDY = Material()  # E = 2.11 MPa, nu = 0.3, e = 0.64, mu = 0.5, k_c = 0
R0 = 22.5e-6
N_OBLIQUE = (0.48, -0.6, 0.64)  # a unit vector

CONFIGS = {
    # free-free, oblique approach with spin on both, spring well inside the cone
    "free_free_oblique_spin": dict(
        ri=R0, rj=R0, mat_i=STUDY, mat_j=STUDY, frozen=False, n=N_OBLIQUE, delta=4e-7,
        vi=(-0.07, 0.05, 0.02), vj=(0.03, -0.02, 0.06), wi=(300.0, -800.0, 1200.0),
        wj=(-500.0, 250.0, 700.0), h0=(1.0e-8, 2.0e-8, 1.125e-8), expect_slide=False),
    # free sphere on a frozen one: m* = m_free, partner velocity and spin zero (as the engine
    # passes them)
    "free_frozen": dict(
        ri=R0, rj=R0, mat_i=STUDY, mat_j=STUDY, frozen=True, n=(0.0, 0.6, 0.8), delta=6e-7,
        vi=(0.04, -0.12, -0.09), vj=(0.0, 0.0, 0.0), wi=(-400.0, 900.0, 150.0),
        wj=(0.0, 0.0, 0.0), h0=(2.0e-8, -1.2e-8, 0.9e-8), expect_slide=False),
    # cohesive, unequal radii and unequal elastic constants (E*, G* mixing, lens area of
    # unequal spheres), sticking
    "cohesive_unequal": dict(
        ri=R0, rj=0.6 * R0, mat_i=Material(cohesion=35e3),
        mat_j=Material(young=5.0e6, poisson=0.25, cohesion=35e3), frozen=False,
        n=(-0.3, 0.2, 0.9), delta=2.5e-7, vi=(0.01, 0.0, -0.02), vj=(-0.005, 0.01, 0.01),
        wi=(100.0, 50.0, -80.0), wj=(-60.0, 300.0, 40.0), h0=(0.0, 0.0, 0.0),
        expect_slide=False),
    # cohesive and sliding: a long spring far outside mu |F_n,Hertz+damping|; with cohesion
    # in the limit (|F_n| including k_c A) the cap would be another value
    "cohesive_sliding": dict(
        ri=R0, rj=R0, mat_i=Material(cohesion=45e3), mat_j=Material(cohesion=45e3),
        frozen=False, n=N_OBLIQUE, delta=3e-7, vi=(0.02, 0.08, -0.01), vj=(-0.02, 0.0, 0.03),
        wi=(0.0, 500.0, -200.0), wj=(1000.0, 0.0, 300.0), h0=(1.2e-6, 0.3e-6, -0.6e-6),
        expect_slide=True),
    # separating fast at a small overlap: -gamma_n v_n outweighs k_n delta, the normal force
    # is attractive (no clamp, as LIGGGHTS); the spring sticks under the cap mu |F_n| of that
    # negative force (a signed cap would make it slide)
    "damping_attractive": dict(
        ri=R0, rj=R0, mat_i=STUDY, mat_j=STUDY, frozen=False, n=(1.0, 0.0, 0.0), delta=2e-9,
        vi=(0.25, 0.03, 0.0), vj=(-0.25, 0.0, -0.02), wi=(0.0, 0.0, 400.0),
        wj=(0.0, 200.0, 0.0), h0=(0.0, 2.5e-7, 0.0), expect_slide=False),
}


def engine_inputs(c):
    """The arguments the engine's force kernel passes to ``pair_force`` for configuration c:
    d = x_i - x_j, m* (m_i for a frozen partner), v_i - v_j (v_i for a frozen partner), the
    pair-type coefficients of ``pair_coefficients``."""
    n = np.asarray(c["n"], float) / np.linalg.norm(c["n"])
    d = n * (c["ri"] + c["rj"] - c["delta"])
    m_i = RHO * 4.0 / 3.0 * np.pi * c["ri"] ** 3
    m_j = RHO * 4.0 / 3.0 * np.pi * c["rj"] ** 3
    ms = m_i if c["frozen"] else m_i * m_j / (m_i + m_j)
    vr = np.asarray(c["vi"], float) - (0.0 if c["frozen"] else np.asarray(c["vj"], float))
    wj = np.zeros(3) if c["frozen"] else np.asarray(c["wj"], float)
    coef = pair_coefficients(c["mat_i"], c["mat_j"])
    return d, m_i, m_j, ms, vr, np.asarray(c["wi"], float), wj, coef


def call_pair_force(d, ri, rj, ms, vr, wi, wj, h0, coef):
    out = pair_force(*d, ri, rj, ms, *vr, *wi, *wj, *h0, coef[P_YSTAR], coef[P_GSTAR],
                     coef[P_GN], coef[P_GT], coef[P_MU], coef[P_KC], DT)
    f, q, h = np.array(out[0:3]), np.array(out[3:6]), np.array(out[6:9])
    return f, q, h, out[9], out[10]


def assert_close(got, want, what, rtol=RTOL):
    """|got - want| <= rtol |want| (vectors: in the Euclidean norm of want)."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    scale = np.linalg.norm(want)
    assert scale > 0, what
    err = np.linalg.norm(got - want)
    assert err <= rtol * scale, f"{what}: got {got}, want {want} (relative error {err / scale:.2e})"


FREE_FREE = [k for k in sorted(CONFIGS) if not CONFIGS[k]["frozen"]]


@pytest.fixture(params=sorted(CONFIGS), scope="module")
def case(request):
    return checked(request.param)


@pytest.fixture(params=FREE_FREE, scope="module")
def free_free_case(request):
    return checked(request.param)


def checked(name):
    """Configuration ``name`` and its reference, after checking that it covers the branch of
    the law it is named for."""
    c = CONFIGS[name]
    ref = reference(c)
    assert ref["slide"] == c["expect_slide"], name
    # well inside or outside the cone, not on its edge
    ratio = ref["k_t"] * np.linalg.norm(ref["h_trial"]) / ref["limit"]
    assert ratio > 1.2 if ref["slide"] else ratio < 0.8, (name, ratio)
    if name == "damping_attractive":
        # attractive, and clearly so: the damping term exceeds the Hertz term by far
        assert ref["fn_hd"] < -ref["f_hertz"] < 0
    if name == "cohesive_sliding":
        # cohesion is large enough that including it in the limit would move the cap by far
        # more than the tolerance
        assert abs(abs(ref["fn"]) - abs(ref["fn_hd"])) > 0.2 * abs(ref["fn_hd"])
    return name, c, ref


def test_pair_force_matches_independent_calculation(case):
    name, c, ref = case
    d, _, _, ms, vr, wi, wj, coef = engine_inputs(c)
    f, q, h, delta, fn = call_pair_force(d, c["ri"], c["rj"], ms, vr, wi, wj, c["h0"], coef)
    # delta = R_i + R_j - r loses the digits of r: compared to 1e-13 of R_i + R_j
    assert_close(delta, ref["delta"], f"{name} overlap",
                 rtol=1e-13 * (c["ri"] + c["rj"]) / c["delta"])
    assert_close(f, ref["F"], f"{name} force on i")
    assert_close(fn, ref["fn"], f"{name} normal force")
    assert_close(h, ref["h"], f"{name} spring after the step")
    # torques as the engine applies them: -c n x F_t with c = R - delta/2 on each side
    assert_close(-(c["ri"] - 0.5 * delta) * q, ref["tau_i"], f"{name} torque on i")
    assert_close(-(c["rj"] - 0.5 * delta) * q, ref["tau_j"], f"{name} torque on j")
    if ref["slide"]:  # the spring is left on the Coulomb limit
        assert ref["k_t"] * np.linalg.norm(h) == pytest.approx(ref["limit"], rel=1e-12)


def test_pair_force_newton_third_law(free_free_case):
    """Evaluated from j's side (d, v_i - v_j and the spring reversed, i and j swapped), the
    law gives the opposite force, the spring reversed and the same n x F_t (the torque on j is
    -c_j n x F_t), i.e. the engine's half list, which adds F to i and subtracts it from j,
    applies the force the law would give j. (A frozen partner is never integrated: no force
    on it is applied.)"""
    name, c, ref = free_free_case
    d, _, _, ms, vr, wi, wj, coef = engine_inputs(c)
    h0 = np.asarray(c["h0"], float)
    f_i, q_i, h_i, delta_i, fn_i = call_pair_force(d, c["ri"], c["rj"], ms, vr, wi, wj, h0, coef)
    f_j, q_j, h_j, delta_j, fn_j = call_pair_force(-d, c["rj"], c["ri"], ms, -vr, wj, wi, -h0,
                                                   coef)
    assert_close(f_j, -f_i, f"{name} F_j = -F_i", rtol=1e-14)
    assert_close(f_j, ref["Fj"], f"{name} force on j")
    assert_close(h_j, -h_i, f"{name} spring seen from j", rtol=1e-14)
    assert_close(q_j, q_i, f"{name} n x F_t seen from j", rtol=1e-14)
    assert_close(-(c["rj"] - 0.5 * delta_j) * q_j, ref["tau_j"], f"{name} torque on j")
    assert delta_j == pytest.approx(delta_i, rel=1e-14) and fn_j == pytest.approx(fn_i, rel=1e-14)


def pair_type_groups():
    """The configurations grouped as the force kernel batches them: one batch per pair type
    (coefficient row) and partner kind (free or frozen)."""
    groups = {}
    for name in sorted(CONFIGS):
        c = CONFIGS[name]
        coef = engine_inputs(c)[-1]
        groups.setdefault((c["frozen"], coef.tobytes()), (coef, []))[1].append(name)
    return [(frozen, coef, names) for (frozen, _), (coef, names) in groups.items()]


def test_batch_kernel_matches_independent_calculation():
    """The engine's own path: each group of configurations written into one scratch block as
    the force kernel gathers them (v_i - v_j, or v_i and a zero partner spin for a frozen
    partner), evaluated by the SIMD batch law, which picks m* itself (m_i for a frozen
    partner) and applies the lever arms, and read back as the kernel scatters them: force,
    both torques, spring and normal force of every contact."""
    from tpmsflow.dem import forces as fk
    groups = pair_type_groups()
    assert sorted(len(names) for _, _, names in groups) == [1, 1, 1, 2]
    assert {frozen for frozen, _, _ in groups} == {False, True}

    def row(s, r, col):
        return np.array([s[(r + a) * BATCH + col] for a in range(3)])

    for frozen, coef, names in groups:
        s = np.zeros(N_SCRATCH * BATCH)
        for col, name in enumerate(names):
            c = CONFIGS[name]
            d, m_i, m_j, _, vr, wi, wj, _ = engine_inputs(c)
            for a in range(3):
                s[(fk._DX + a) * BATCH + col] = d[a]
                s[(fk._VR + a) * BATCH + col] = vr[a]
                s[(fk._WI + a) * BATCH + col] = wi[a]
                s[(fk._WJ + a) * BATCH + col] = wj[a]
                s[(fk._H0 + a) * BATCH + col] = c["h0"][a]
            s[fk._RI * BATCH + col] = c["ri"]
            s[fk._RJ * BATCH + col] = c["rj"]
            s[fk._MI * BATCH + col] = m_i
            s[fk._MJ * BATCH + col] = 0.0 if frozen else m_j  # the kernel leaves it unset
        _batch_law(s, len(names), coef[P_YSTAR], coef[P_GSTAR], coef[P_GN], coef[P_GT],
                   coef[P_MU], coef[P_KC], DT, frozen)
        for col, name in enumerate(names):
            ref = reference(CONFIGS[name])
            assert_close(row(s, fk._F, col), ref["F"], f"{name} force on i (batch)")
            assert_close(row(s, fk._TI, col), ref["tau_i"], f"{name} torque on i (batch)")
            assert_close(row(s, fk._TJ, col), ref["tau_j"], f"{name} torque on j (batch)")
            assert_close(row(s, fk._H, col), ref["h"], f"{name} spring (batch)")
            assert_close(s[fk._FN * BATCH + col], ref["fn"], f"{name} normal force (batch)")


def test_pair_coefficients_and_kick_factors():
    """The per-pair-type row (E*, G*, damping prefactors) and the integrator's kick factors
    dt/2m, dt/2I with I = 0.4 m R^2 (solid sphere), from their definitions."""
    mat_i, mat_j = Material(), Material(young=5.0e6, poisson=0.25, restitution=0.64)
    coef = pair_coefficients(mat_i, mat_j)
    e_eff = 1.0 / ((1 - 0.3**2) / 2.11e6 + (1 - 0.25**2) / 5.0e6)
    g_eff = 1.0 / (2 * 1.7 * 1.3 / 2.11e6 + 2 * 1.75 * 1.25 / 5.0e6)
    le = math.log(0.64)
    b = -2.0 * math.sqrt(5.0 / 6.0) * le / math.sqrt(le * le + math.pi**2)
    assert coef[P_YSTAR] == pytest.approx(e_eff, rel=RTOL)
    assert coef[P_GSTAR] == pytest.approx(g_eff, rel=RTOL)
    # gamma_n = c_n sqrt(sqrt(R* delta) m*) must be -2 sqrt(5/6) beta sqrt(2 E* sqrt(R* delta) m*)
    assert coef[P_GN] == pytest.approx(b * math.sqrt(2.0 * e_eff), rel=RTOL)
    assert coef[P_GT] == pytest.approx(b * math.sqrt(8.0 * g_eff), rel=RTOL)
    # the study's values (docs/model.md §2): E* = 1.1593 MPa, G* = 0.23869 MPa, beta = -0.14065
    study = pair_coefficients(Material(), Material())
    assert study[P_YSTAR] == pytest.approx(1.159340659e6, rel=1e-9)
    assert study[P_GSTAR] == pytest.approx(2.386877828e5, rel=1e-9)
    assert math.log(0.64) / math.hypot(math.log(0.64), math.pi) == pytest.approx(
        -0.1406455462, rel=1e-9)
    m = np.array([RHO * 4 / 3 * np.pi * R0**3, RHO * 4 / 3 * np.pi * (0.6 * R0) ** 3])
    rad = np.array([R0, 0.6 * R0])
    hm, hr = kick_factors(m, rad, DT)
    np.testing.assert_allclose(hm, DT / (2 * m), rtol=RTOL)
    np.testing.assert_allclose(hr, DT / (2 * 0.4 * m * rad**2), rtol=RTOL)
