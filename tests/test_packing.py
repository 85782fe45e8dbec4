"""Random packings: solid fraction, overlaps, determinism, the sphere-box volume, bad input."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from tpmsflow import packing, params

D = params.D_PARTICLE
L_SMALL = 10 * D  # ~1200 particles: seconds


@pytest.fixture(scope="module")
def small():
    return packing.make_packing(L_SMALL, seed=1, progress_every=0)


@pytest.fixture(scope="module")
def l20():
    return packing.make_packing(20 * D, seed=0, progress_every=0)


def _brute_max_overlap(pos, d, L):
    """All pairs, minimum image: independent of the cell list."""
    best = 0.0
    for i in range(len(pos) - 1):
        dx = pos[i + 1:] - pos[i]
        dx -= L * np.round(dx / L)
        r = np.sqrt(np.einsum("ij,ij->i", dx, dx))
        best = max(best, float(np.max(d - r)))
    return best / d


def test_packing_contract(small):
    ds = small
    assert ds["position"].dims == ("particle", "axis")
    assert list(ds["axis"].values) == ["x", "y", "z"]
    for k in ("seed", "L", "d", "phi_target", "phi_measured", "max_overlap_over_d", "box_lo", "box_hi"):
        assert k in ds.attrs, k
    for name, var in ds.variables.items():
        assert var.attrs.get("units") and var.attrs.get("long_name"), name
    a = L_SMALL / 2
    assert np.all(ds["position"].values >= -a) and np.all(ds["position"].values < a)
    np.testing.assert_array_equal(ds["radius"].values, D / 2)  # monodisperse, exactly d/2
    assert ds.sizes["particle"] == packing.n_particles(L_SMALL, D, 0.62)
    assert list(ds.attrs["box_lo"]) == [-a] * 3 and list(ds.attrs["box_hi"]) == [a] * 3


def test_overlap_below_tolerance_by_brute_force(small):
    ds = small
    ov = _brute_max_overlap(ds["position"].values, D, L_SMALL)
    assert ov < 0.005
    assert ds.attrs["max_overlap_over_d"] == pytest.approx(ov, abs=1e-12)


def test_solid_fraction_at_20d(l20):
    ds = l20
    assert ds.sizes["particle"] == 9473
    assert ds.attrs["phi_global"] == pytest.approx(0.62, abs=1e-4)
    assert ds.attrs["phi_measured"] == pytest.approx(0.62, abs=0.005)
    assert ds.attrs["max_overlap_over_d"] < 0.005
    # homogeneous up to the faces (no wall layering): the centres are as dense in a 2 d slab
    # along each face as in the bulk (the spheres' volume there is of course cut by the face)
    a = 10 * D
    pos = ds["position"].values
    v = math.pi * D**3 / 6
    for k in range(3):
        for side in (-1, 1):
            n = np.sum(side * pos[:, k] > a - 2 * D)
            assert n * v / (2 * D * (2 * a) ** 2) == pytest.approx(0.62, abs=0.03)


def test_same_seed_same_packing_other_seed_other_packing(small):
    again = packing.make_packing(L_SMALL, seed=1, progress_every=0)
    np.testing.assert_array_equal(again["position"].values, small["position"].values)
    other = packing.make_packing(L_SMALL, seed=2, progress_every=0)
    assert other.attrs["seed"] == 2
    assert not np.allclose(np.sort(other["position"].values[:, 0]), np.sort(small["position"].values[:, 0]))


def test_result_does_not_depend_on_thread_count(small):
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one thread only")
    two = packing.make_packing(L_SMALL, seed=1, progress_every=0, n_threads=2)
    np.testing.assert_array_equal(two["position"].values, small["position"].values)


def test_save_and_load_roundtrip(small, tmp_path):
    path = packing.save_packing(small, tmp_path / "p.nc")
    back = packing.load_packing(path)
    np.testing.assert_array_equal(back["position"].values, small["position"].values)
    assert back.attrs["seed"] == 1
    assert not list(tmp_path.glob(".*.tmp"))  # the atomic writer left no temporary behind


# --- the solid-fraction measurement ----------------------------------------------------------

def test_sphere_box_volume_exact_cases():
    r = 1.0
    lo, hi = (-5.0, -5.0, -5.0), (5.0, 5.0, 5.0)
    full = 4 / 3 * math.pi
    # inside, outside, cut by one face (spherical cap), by two faces through the centre (quarter)
    pos = np.array([[0, 0, 0], [9, 0, 0], [4.5, 0, 0], [5, 5, 0], [5, 5, 5]], float)
    v = packing.sphere_box_volume(pos, np.full(len(pos), r), lo, hi)
    h = 0.5  # cap height outside at x = 4.5
    cap = math.pi * h * h * (3 * r - h) / 3
    np.testing.assert_allclose(v, [full, 0.0, full - cap, full / 4, full / 8], rtol=1e-4)


def test_sphere_box_volume_against_monte_carlo():
    rng = np.random.default_rng(0)
    lo, hi = np.zeros(3), np.array([1.0, 1.2, 0.9])
    pos = np.array([[0.1, 0.15, 0.05], [0.95, 0.3, 0.85]])
    rad = np.array([0.3, 0.25])
    v = packing.sphere_box_volume(pos, rad, lo, hi)
    for i in range(2):
        u = rng.uniform(-1, 1, (400_000, 3)) * rad[i]
        u = u[np.einsum("ij,ij->i", u, u) < rad[i] ** 2] + pos[i]
        inside = np.all((u >= lo) & (u <= hi), axis=1).mean()
        assert v[i] == pytest.approx(inside * 4 / 3 * math.pi * rad[i] ** 3, rel=5e-3)


# --- bad input -------------------------------------------------------------------------------

def test_cube_smaller_than_8d_raises():
    with pytest.raises(ValueError, match=r"L = .*7.*allowed: L >= 8 d"):
        packing.make_packing(7 * D)


@pytest.mark.parametrize("phi", [0.3, 0.64, 0.7, 0.1])
def test_phi_outside_range_raises(phi):
    with pytest.raises(ValueError, match=rf"phi = {phi}.*allowed: 0.3 < phi < 0.64"):
        packing.make_packing(10 * D, phi=phi)


def test_jammed_packing_stops_early_with_the_reason():
    """phi = 0.639 at L = 8 d (seed 2) jams near a largest overlap of 1e-2 d: the relaxation stops
    once the overlap has not fallen 1 % below its best for stall_iter iterations, long before
    max_iter, and says so (a jammed L = 12 d packing spent 13 min reaching max_iter before)."""
    stall = 5000
    with pytest.raises(RuntimeError, match=r"jammed.*stall_iter = 5000.*not reachable") as err:
        packing.make_packing(8 * D, phi=0.639, seed=2, progress_every=0, stall_iter=stall)
    best_it = int(re.search(r"\(iteration (\d+)\)", str(err.value)).group(1))
    assert best_it + stall < 1_000_000  # stopped by the stall check, not by max_iter


def test_eta_is_unknown_when_the_overlap_hardly_decays():
    # overlap 1e-3 -> 0.9999e-3 d over 1000 iterations of 1 s each: ~7e7 s to 1e-6 d
    hist = [(i * 1000, 1e-3 * (1 - 1e-4 * i), float(i * 1000)) for i in range(8)]
    assert packing._eta(hist, 8000, 1e-3 * (1 - 8e-4), 1e-6, 8000.0).startswith("unknown (")
    fast = [(i * 100, 1e-3 * 0.5 ** i, float(i)) for i in range(8)]  # halving every 100 it, 1 s
    eta = packing._eta(fast, 800, 1e-3 * 0.5 ** 8, 1e-6, 8.0)
    # log2(0.5**8 * 1e-3 / 1e-6) = 1.97 halvings of 1 s each
    assert eta.startswith("0:00:02")


def test_bad_diameter_raises():
    with pytest.raises(ValueError, match=r"d = .*allowed"):
        packing.make_packing(10 * D, d=-1.0)


@pytest.mark.slow
def test_solid_fraction_and_overlap_at_40d():
    ds = packing.make_packing(40 * D, seed=3, progress_every=0)
    assert ds.attrs["phi_measured"] == pytest.approx(0.62, abs=0.005)
    assert ds.attrs["max_overlap_over_d"] < 0.005


# --- structure: contact number, bond order ----------------------------------------------------

def _fcc(n_cells, spacing):
    """fcc lattice of n_cells³ cubic cells with nearest-neighbour distance ``spacing``."""
    a = spacing * math.sqrt(2.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.array([[i, j, k] for i in range(n_cells) for j in range(n_cells) for k in range(n_cells)])
    return ((g[:, None, :] + basis[None]) * a).reshape(-1, 3), n_cells * a


def test_structure_of_fcc_is_the_closed_form():
    """Periodic fcc at contact: z = 12, and every particle's 12 bonds give Q6 = q6 =
    sqrt(4π/13 Σ_m |<Y6m>|²) = 0.57452 (Steinhardt, Nelson & Ronchetti 1983, Table I)."""
    x, L = _fcc(5, 1.0)
    st = packing.structure(x - L / 2, L, 1.0)
    assert st["contact_number_z"] == 12.0
    assert st["q6_global"] == pytest.approx(0.57452, abs=1e-5)
    assert st["q6_local_mean"] == pytest.approx(0.57452, abs=1e-5)
    assert st["max_overlap_over_d"] < 1e-12
    # spread out to 1.0015 d: no pair within the contact gap, same bond order
    x2, L2 = _fcc(5, 1.0015)
    st2 = packing.structure(x2 - L2 / 2, L2, 1.0)
    assert st2["contact_number_z"] == 0.0 and st2["q6_global"] == pytest.approx(0.57452, abs=1e-5)


def test_structure_z_matches_brute_force(small):
    """z and the largest overlap of a random packing against all pairs with the minimum image."""
    pos = small["position"].values
    d, L = small.attrs["d"], small.attrs["L"]
    n = len(pos)
    close, best = 0, 0.0
    for i in range(n - 1):
        dx = pos[i + 1:] - pos[i]
        dx -= L * np.round(dx / L)
        r = np.sqrt(np.einsum("ij,ij->i", dx, dx)) / d
        close += int(np.count_nonzero(r < packing.CONTACT_GAP))
        best = max(best, 1.0 - float(r.min()))
    assert small.attrs["contact_number_z"] == pytest.approx(2 * close / n, abs=1e-12)
    assert packing.structure(pos, L, d)["max_overlap_over_d"] == pytest.approx(max(best, 0.0), abs=1e-12)
    # a random packing near φ = 0.62: no crystalline order
    assert small.attrs["q6_global"] < 0.1 and 0.3 < small.attrs["q6_local_mean"] < 0.5


def test_default_packing_is_prestress_free(small):
    """The default relaxation leaves overlaps below OVERLAP_TOL = 1e-6 d (measured over all pairs)."""
    assert packing.OVERLAP_TOL == 1e-6
    assert small.attrs["overlap_tol"] == 1e-6
    pos = small["position"].values
    assert _brute_max_overlap(pos, small.attrs["d"], small.attrs["L"]) < 1e-6


#: sha256 of ``position`` (float64, C order) of the paper's packing: L = 100 d, φ = 0.62, seed 1,
#: default tolerance; made by make_packing on 2 threads (258 s, 1653 FIRE iterations, numba 0.68.1,
#: numpy 2.4.6); results/paper/README.md quotes it
PAPER_PACKING_SHA256 = "7b9a75373080ba681e6a77fe595edf2415f5d2fbd1bf255a447a9ddf08fd02af"


@pytest.mark.slow
def test_paper_packing_regenerates_bitwise():
    """The 100 d packing behind the committed paper runs regenerates bit for bit from its seed
    (about 5 min on 2 threads; run with -m slow)."""
    import hashlib

    ds = packing.make_packing(100 * D, seed=1, progress_every=0)
    assert ds.sizes["particle"] == 1_184_113
    assert hashlib.sha256(np.ascontiguousarray(ds["position"].values).tobytes()).hexdigest() == PAPER_PACKING_SHA256
