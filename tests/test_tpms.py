"""TPMS geometry: surfaces, gradients, symmetries, the paper's shell constants, shell rules, carving."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import xarray as xr

from tpmsflow import tpms

D = 45e-6
T = 4 * D

pytestmark = pytest.mark.nojit_ok


def _points(n=400, seed=0):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 3))


def _fake_packing(L_over_d, n, seed=0, d=D):
    """Uniform random centres in the cube: a stand-in packing (carving only reads positions)."""
    L = L_over_d * d
    pos = np.random.default_rng(seed).uniform(-L / 2, L / 2, (n, 3))
    return xr.Dataset(
        {"position": (("particle", "axis"), pos), "radius": (("particle",), np.full(n, d / 2))},
        coords={"axis": ["x", "y", "z"]},
        attrs={"L": L, "d": d, "seed": seed},
    )


# --- surfaces and gradients ---------------------------------------------------------------

@pytest.mark.parametrize("geometry", tpms.GEOMETRIES)
def test_gradient_matches_central_differences(geometry):
    p = _points()
    g = tpms.surface_gradient(geometry, *p.T)
    h = 1e-6
    fd = np.empty_like(g)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd[:, k] = (tpms.surface(geometry, *(p + e).T) - tpms.surface(geometry, *(p - e).T)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("geometry", tpms.GEOMETRIES)
def test_physical_gradient_matches_central_differences(geometry):
    L = 20 * D
    x = _points(200, 1) / np.pi * (L / 2)
    f, g = tpms.evaluate(geometry, x, L)
    h = 1e-6 * L
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd = (tpms.evaluate(geometry, x + e, L)[0] - tpms.evaluate(geometry, x - e, L)[0]) / (2 * h)
        np.testing.assert_allclose(g[:, k], fd, rtol=1e-6, atol=1e-6 / L)


@pytest.mark.parametrize("geometry", tpms.GEOMETRIES)
def test_periodic_with_the_cell(geometry):
    p = _points()
    f = tpms.surface(geometry, *p.T)
    for k in range(3):
        q = p.copy()
        q[:, k] += 2 * np.pi
        np.testing.assert_allclose(tpms.surface(geometry, *q.T), f, atol=1e-12)


def test_reduced_coordinates_are_the_paper_mapping():
    L = 20 * D
    a = L / 2
    np.testing.assert_allclose(tpms.reduced([[a, 0.0, -a]], L), [[0.0, -np.pi, -2 * np.pi]])


# every permutation of the axes for the cubic surfaces, the cyclic ones for Gyroid and I2-Y
_PERMS = {
    "schwarz_p": list(itertools.permutations(range(3))),
    "diamond": list(itertools.permutations(range(3))),
    "iwp": list(itertools.permutations(range(3))),
    "frd": list(itertools.permutations(range(3))),
    "gyroid": [(0, 1, 2), (1, 2, 0), (2, 0, 1)],
    "i2y": [(0, 1, 2), (1, 2, 0), (2, 0, 1)],
}


@pytest.mark.parametrize("geometry", tpms.GEOMETRIES)
def test_axis_permutation_symmetry(geometry):
    p = _points()
    f = tpms.surface(geometry, *p.T)
    for perm in _PERMS[geometry]:
        np.testing.assert_allclose(tpms.surface(geometry, *p[:, perm].T), f, atol=1e-12)
    if geometry in ("gyroid", "i2y"):  # chiral / lower symmetry: a swap of two axes is not a symmetry
        assert not np.allclose(tpms.surface(geometry, *p[:, [1, 0, 2]].T), f)


def test_half_period_shifts():
    p = _points()
    pi = np.pi

    def f(g, q):
        return tpms.surface(g, *q.T)

    # Schwarz-P: the two labyrinths swap under the shift by half a period along the body diagonal
    np.testing.assert_allclose(f("schwarz_p", p + pi), -f("schwarz_p", p), atol=1e-12)
    # Diamond: already under half a period along one axis
    for k in range(3):
        e = np.zeros(3)
        e[k] = pi
        np.testing.assert_allclose(f("diamond", p + e), -f("diamond", p), atol=1e-12)
    # Gyroid: a pure half-period shift along the diagonal maps f to +f; the labyrinths swap under
    # inversion and under the glide (x̄, ȳ, z̄) -> (−x̄, ȳ, z̄ + π)
    np.testing.assert_allclose(f("gyroid", p + pi), f("gyroid", p), atol=1e-12)
    np.testing.assert_allclose(f("gyroid", -p), -f("gyroid", p), atol=1e-12)
    glide = np.column_stack([-p[:, 0], p[:, 1], p[:, 2] + pi])
    np.testing.assert_allclose(f("gyroid", glide), -f("gyroid", p), atol=1e-12)
    # I-WP and I2-Y: invariant under the body-diagonal half shift; F-RD under face-diagonal ones
    np.testing.assert_allclose(f("iwp", p + pi), f("iwp", p), atol=1e-12)
    np.testing.assert_allclose(f("i2y", p + pi), f("i2y", p), atol=1e-12)
    for e in ((pi, pi, 0), (pi, 0, pi), (0, pi, pi)):
        np.testing.assert_allclose(f("frd", p + np.array(e)), f("frd", p), atol=1e-12)
    # and the non-congruent sides: no sign flip under the diagonal shift
    for g in ("iwp", "frd", "i2y"):
        assert not np.allclose(f(g, p + pi), -f(g, p))


@pytest.mark.parametrize("geometry", ["schwarz_p", "gyroid", "diamond"])
def test_congruent_sides_split_the_cube_in_half(geometry):
    fr = tpms.volume_fractions(geometry, 20 * D, "level_set", T, D, n=48)
    assert fr["fraction_negative"] == pytest.approx(0.5, abs=2e-3)
    assert fr["fraction_positive"] == pytest.approx(0.5, abs=2e-3)


def test_schwarz_p_negative_side_is_the_central_chamber():
    L = 20 * D
    f, _ = tpms.evaluate("schwarz_p", np.array([[0.0, 0.0, 0.0], [L / 2, 0, 0], [L / 2, L / 2, L / 2]]), L)
    assert f[0] == pytest.approx(-3.0)  # cube centre: deepest point of the negative side
    assert f[1] < 0  # the chamber opens onto the face centres
    assert f[2] == pytest.approx(3.0)  # corners: the other labyrinth
    assert tpms.DEFAULT_SIDE == "negative"


# --- the paper's level-set constants, by the numerical one-line procedure ------------------

@pytest.mark.parametrize("L_over_d", [20, 40, 100])
@pytest.mark.parametrize("n", [2, 4, 6])
def test_paper_constants_reproduced(L_over_d, n):
    L = L_over_d * D
    a = L / 2
    c = math.sin(n * math.pi * D / (2 * a))
    C2, C3 = tpms.level_set_constants("schwarz_p", L, n * D)
    assert C2 == pytest.approx(c, abs=1e-9) and C3 == pytest.approx(-c, abs=1e-9)
    C2, C3 = tpms.level_set_constants("gyroid", L, n * D)
    assert C2 == pytest.approx(math.sqrt(2) * c, abs=1e-9) and C3 == pytest.approx(-math.sqrt(2) * c, abs=1e-9)
    assert tpms.paper_constants("gyroid", L, n * D) == pytest.approx((C2, C3), abs=1e-9)


def test_paper_line_is_the_one_found():
    # Schwarz-P: x = a, y = 0 (x̄ = 0, ȳ = −π), along z, as in the paper's appendix A
    cands = tpms.perpendicular_crossings("schwarz_p")
    assert all(c[4] == pytest.approx(1.0) for c in cands)
    assert any(c[3] == 2 and abs(c[0]) < 1e-6 and abs(abs(c[1]) - np.pi) < 1e-6 for c in cands)
    # Gyroid: x = a, y = ±a/2 (x̄ = 0, ȳ = −π/2 or −3π/2), along z, |∂f/∂z̄| = √2 (appendix B)
    cands = tpms.perpendicular_crossings("gyroid")
    assert cands[0][4] == pytest.approx(math.sqrt(2))
    assert any(c[3] == 2 and abs(c[0]) < 1e-6 and abs(abs(c[1]) - np.pi / 2) < 1e-6 for c in cands)


@pytest.mark.parametrize("geometry", tpms.GEOMETRIES)
@pytest.mark.parametrize("L_over_d", [40, 100])
def test_level_set_shell_is_t_thick_along_the_line(geometry, L_over_d):
    """Inverting the procedure: along the chosen line, f = C2 and f = C3 lie t/2 from f = 0."""
    from scipy.optimize import brentq

    L = L_over_d * D
    a = L / 2
    C2, C3 = tpms.level_set_constants(geometry, L, T)
    assert C3 < 0 < C2
    x, y, z, axis, _ = tpms.perpendicular_crossings(geometry)[0]
    p = np.array([x, y, z])
    e = np.zeros(3)
    e[axis] = 1.0
    if tpms.surface_gradient(geometry, *p)[axis] < 0:
        e = -e
    half = np.pi * (T / 2) / a

    def g(s, c):
        q = p + s * e
        return tpms.surface(geometry, *q) - c

    s2 = brentq(g, 0.0, 1.5 * half, args=(C2,))
    s3 = brentq(g, -1.5 * half, 0.0, args=(C3,))
    assert s2 == pytest.approx(half, rel=1e-9)
    assert s3 == pytest.approx(-half, rel=1e-9)


def test_narrow_channel_clamps_with_a_warning():
    # F-RD's positive channel along the chosen line is a/3 wide: thinner than 4 d at L = 20 d
    with pytest.warns(UserWarning, match="thinner than t/2"):
        C2, C3 = tpms.level_set_constants("frd", 20 * D, T)
    assert C2 == pytest.approx(1.0, abs=1e-6)  # the maximum of f along the line


# --- distance to the surface and the two shell rules ---------------------------------------

@pytest.mark.parametrize("geometry", tpms.GEOMETRIES)
def test_signed_distance_against_dense_surface_sampling(geometry):
    """Root-search distance vs. brute force: nearest of a fine cloud of surface points."""
    from scipy.spatial import cKDTree

    L = 20 * D
    a = L / 2
    rng = np.random.default_rng(3)
    # points within ~2 d of the surface, where the shell is decided
    x = rng.uniform(-a, a, (20000, 3))
    x = x[np.abs(tpms.first_order_distance(geometry, x, L)) < 2.5 * D][:400]
    s = tpms.signed_distance(geometry, x, L)
    # surface cloud: a 160³ grid over the cube and a margin, Newton-projected onto f = 0
    n = 160
    c = np.linspace(-1.25 * a, 1.25 * a, n)
    X = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    f, g = tpms.evaluate(geometry, X, L)
    gn2 = np.einsum("ij,ij->i", g, g)
    X = X[np.abs(f) < (c[1] - c[0]) * np.sqrt(gn2)]
    for _ in range(8):
        f, g = tpms.evaluate(geometry, X, L)
        X = X - (f / np.einsum("ij,ij->i", g, g))[:, None] * g
    dist, _ = cKDTree(X).query(x)
    spacing = (c[1] - c[0])
    # never farther than the brute-force nearest point; never nearer than it by more than the
    # cloud's gaps (about one grid spacing)
    assert np.all(np.abs(s) <= dist + 1e-3 * D)
    assert np.all(np.abs(s) >= dist - spacing)
    assert np.median(dist - np.abs(s)) < 0.05 * spacing
    assert np.all(np.sign(s) == np.sign(tpms.evaluate(geometry, x, L)[0]))


def test_first_order_distance_is_the_first_newton_step_near_the_surface():
    L = 100 * D
    x = np.random.default_rng(0).uniform(-L / 2, L / 2, (5000, 3))
    s1 = tpms.first_order_distance("gyroid", x, L)
    near = np.abs(s1) < 0.2 * D
    s = tpms.signed_distance("gyroid", x[near], L)
    np.testing.assert_allclose(s, s1[near], atol=2e-3 * D)


@pytest.mark.parametrize("geometry", tpms.GEOMETRIES)
def test_distance_rule_shell_within_half_thickness(geometry):
    ds = tpms.carve(_fake_packing(20, 6000), geometry, rule="distance", thickness=T)
    shell = ds["kind"].values == tpms.SHELL
    s = np.abs(ds["surface_distance"].values)
    assert shell.sum() > 0 and (~shell).sum() > 0
    assert np.all(s[shell] <= 0.5 * T * 1.01)
    assert np.all(s[~shell] > 0.5 * T)
    assert ds.attrs["min_powder_surface_distance"] > 0.5 * T
    assert ds.attrs["max_shell_surface_distance"] <= 0.5 * T * 1.01
    # powder on the requested side
    assert np.all(ds["f_value"].values[~shell] < 0)


@pytest.mark.parametrize("geometry", ["schwarz_p", "gyroid", "iwp"])
def test_level_set_rule_matches_its_constants(geometry):
    ds = tpms.carve(_fake_packing(40, 8000), geometry, rule="level_set", side="positive")
    f = ds["f_value"].values
    shell = ds["kind"].values == tpms.SHELL
    assert np.all((f[shell] >= ds.attrs["C3"]) & (f[shell] <= ds.attrs["C2"]))
    assert np.all(f[~shell] > ds.attrs["C2"])
    assert ds.attrs["min_powder_surface_distance"] < 0.5 * T  # thinner than t somewhere
    if geometry != "iwp":
        # the paper's line is where |∇f| is smallest on the surface: the level set is at most t
        # thick (exactly t along the line). Not so for I-WP, whose |∇f| is smallest off any axis line.
        assert ds.attrs["max_shell_surface_distance"] <= 0.5 * T * 1.01


def test_carved_dataset_contract():
    pk = _fake_packing(20, 6000, seed=7)
    ds = tpms.carve(pk, "schwarz_p")
    for v in ("position", "radius", "kind", "surface_distance"):
        assert v in ds
    assert ds["position"].dims == ("particle", "axis") and list(ds["axis"].values) == ["x", "y", "z"]
    assert ds["kind"].dtype == np.int8
    for k in ("geometry", "shell_rule", "shell_thickness", "side", "C2", "C3", "n_powder", "n_shell",
              "seed", "L", "d", "fraction_negative", "min_powder_surface_distance"):
        assert k in ds.attrs, k
    assert ds.attrs["geometry"] == "schwarz_p" and ds.attrs["shell_rule"] == "level_set"
    assert ds.attrs["side"] == "negative" and ds.attrs["seed"] == 7
    assert ds.attrs["shell_thickness"] == pytest.approx(4 * D)
    assert ds.attrs["n_powder"] + ds.attrs["n_shell"] == ds.sizes["particle"]
    assert ds.attrs["n_powder"] == int(np.sum(ds["kind"].values == 0))
    assert int(ds["shell_distance_hist"].sum()) == ds.attrs["n_shell"]
    assert int(ds["powder_distance_hist"].sum()) == ds.attrs["n_powder"]
    for name, var in ds.variables.items():
        assert var.attrs.get("units") and var.attrs.get("long_name"), name
    assert "C2" not in tpms.carve(pk, "schwarz_p", rule="distance").attrs


def test_sides_partition_the_packing():
    pk = _fake_packing(20, 5000)
    neg = tpms.carve(pk, "diamond", side="negative")
    pos = tpms.carve(pk, "diamond", side="positive")
    assert neg.attrs["n_shell"] == pos.attrs["n_shell"]
    assert neg.attrs["n_powder"] + pos.attrs["n_powder"] + neg.attrs["n_shell"] == 5000


# --- bad input -----------------------------------------------------------------------------

def test_unknown_geometry_names_value_and_allowed():
    with pytest.raises(ValueError, match=r"'neovius'.*schwarz_p, gyroid, diamond, iwp, frd, i2y"):
        tpms.surface("neovius", 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="neovius"):
        tpms.carve(_fake_packing(20, 100), "neovius")


def test_shell_thickness_not_below_the_cell_raises():
    L = 20 * D
    with pytest.raises(ValueError, match=r"thickness = .*allowed: 0 < thickness < L"):
        tpms.level_set_constants("schwarz_p", L, L)
    with pytest.raises(ValueError, match=r"thickness = .*allowed"):
        tpms.carve(_fake_packing(20, 100), "gyroid", thickness=1.5 * L)
    with pytest.raises(ValueError, match=r"thickness = "):
        tpms.carve(_fake_packing(20, 100), "gyroid", rule="distance", thickness=-D)


def test_unknown_rule_and_side_raise():
    pk = _fake_packing(20, 100)
    with pytest.raises(ValueError, match=r"'thick'.*level_set, distance"):
        tpms.carve(pk, "gyroid", rule="thick")
    with pytest.raises(ValueError, match=r"'left'.*negative, positive"):
        tpms.carve(pk, "gyroid", side="left")
