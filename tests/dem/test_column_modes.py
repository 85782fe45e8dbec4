"""A column of spheres on a frozen sphere under gravity: small oscillations about its rest state
follow the linearised chain of Hertz contacts with the damping law of docs/model.md §3.3.

Closed form (linear algebra): contact k carries the weight of the spheres above it, W_k; its
rest overlap solves (4/3) E* sqrt(R*) delta_k^1.5 = W_k, its tangent stiffness is
S_k = 2 E* sqrt(R* delta_k) and its damping gamma_k = -2 sqrt(5/6) beta sqrt(S_k m*_k)
(m* = m/2 between free spheres, m at the frozen floor; docs/model.md §3.3). Displacements u about the rest
state obey m u'' = -K u - C u' with K, C tridiagonal from S_k, gamma_k, solved exactly with the
matrix exponential. This checks the contact law where many contacts act together (what sets
how long a tall bed rings after it has come to rest: the settling rule of
benchmarks/scenes.py), beyond the binary collisions of test_collisions.py.
"""

import numpy as np
import pytest
from scipy.linalg import eigh, expm

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state
from tpmsflow.dem.contact import damping_beta
from tpmsflow.params import D_PARTICLE

pytestmark = pytest.mark.nojit_ok  # ~6 s as plain Python

G = 9.81  # [m s-2]
D = D_PARTICLE  # [m]
R = D / 2


def chain(n, e, mass, ystar):
    """Rest overlaps delta (n,) [m] of contacts 1..n (floor first) and the linear system
    matrix (2n, 2n) [s-1] of y = (u, u') of the n free spheres of a column on a frozen one
    (``mass``, ``ystar``: the fixtures)."""
    m = mass()
    rs = R / 2
    w = (n - np.arange(n)) * m * G  # weight on each contact [N]
    delta = (w / (4 / 3 * ystar() * np.sqrt(rs))) ** (2 / 3)
    s = 2 * ystar() * np.sqrt(rs * delta)  # [N m-1]
    ms = np.full(n, m / 2)
    ms[0] = m  # the frozen floor is infinitely heavy
    gam = -2 * np.sqrt(5 / 6) * damping_beta(e) * np.sqrt(s * ms)  # [N s m-1]

    def tri(a):  # contact k joins sphere k - 1 (k = 0: the floor) and sphere k
        out = np.diag(a.copy())
        out[:-1, :-1] += np.diag(a[1:])
        out -= np.diag(a[1:], 1) + np.diag(a[1:], -1)
        return out

    k, c = tri(s), tri(gam)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-k / m, -c / m]])
    return delta, k, a


def test_column_oscillation_matches_linearised_hertz_chain(big, mass, ystar):
    n, e, dt = 20, 0.64, 1e-6
    delta, k, a = chain(n, e, mass, ystar)
    w2, phi = eigh(k, mass() * np.eye(n))
    period = 2 * np.pi / np.sqrt(w2[0])  # lowest mode, ~1.25 ms
    z_rest = np.cumsum(D - delta)
    amp = 2e-3 * delta[-1]  # top sphere's displacement [m]: linear (error ~ amp^2)
    u0 = phi[:, 0] / phi[-1, 0] * amp  # the lowest undamped mode's shape, at rest
    x = np.zeros((n + 1, 3))
    x[1:, 2] = z_rest + u0
    sim = Simulation(make_state(x, R, kind=[FROZEN] + [FREE] * n), *big,
                     material=Material(restitution=e), dt=dt)
    ids = np.arange(1, n + 1)
    y0 = np.concatenate([u0, np.zeros(n)])
    per = int(round(4 * period / dt / 40))
    err, top = 0.0, []
    for _ in range(40):  # four periods of the lowest mode
        sim.run(per)
        u = sim.x[sim.by_id(ids), 2] - z_rest
        lin = (expm(a * sim.time) @ y0)[:n]
        err = max(err, float(np.abs(u - lin).max()))
        top.append(u[-1])
    # every sphere within 2e-3 of the amplitude at every sample (measured 3.7e-4 at dt = 1 us,
    # 1.8e-4 at 0.5 us: the integrator's error, not the law's)
    assert err < 2e-3 * amp
    # the column is damped as the law says: after four periods the top has lost ~17 %
    # (mode damping ratio 0.0072); with e = 0.70 (20 % less damping) it would have lost ~14 %,
    # a difference the tolerance above rejects more than tenfold
    assert top[-1] == pytest.approx(0.833 * amp, rel=5e-3)
    alt = (expm(chain(n, 0.70, mass, ystar)[2] * sim.time) @ y0)[n - 1]
    assert abs(alt - top[-1]) > 10 * 2e-3 * amp
    # the column stays on its axis: all forces are along z
    assert np.all(sim.x[:, :2] == 0.0)
