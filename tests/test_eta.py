"""The discharge ETA from the work left (issue 31.8): a run's cost per step falls with the powder
inside, so an ETA that assumes a constant cost per step (elapsed x steps left / steps done) runs
far ahead of the truth; :class:`tpmsflow.discharge.EtaEstimator` uses the recent cost per
particle-step and projects the particles inside at the recent outflow."""

import math

import pytest

from tpmsflow.discharge import EtaEstimator, remaining_particle_steps


def test_remaining_particle_steps_closed_forms():
    assert remaining_particle_steps(100, 0.0, 50) == 5000  # nobody leaves: n x S
    assert remaining_particle_steps(100, 1.0, 50) == 100 * 50 - 0.5 * 50**2  # still some left at the end
    assert remaining_particle_steps(100, 1.0, 1000) == 0.5 * 100 * 100  # empty after 100 steps
    assert remaining_particle_steps(0, 1.0, 1000) == 0.0


def draining_run(n0=10000, n_total=100000, drain_steps=60000, cost=2e-7):
    """A run whose free particles leave linearly over drain_steps and whose wall time is exactly
    cost x particle-steps: the true time left is known at every step."""
    def n_free(step):
        return max(0.0, n0 * (1 - step / drain_steps))

    def particle_steps(step):  # integral of n_free from 0 to step
        s = min(step, drain_steps)
        return n0 * (s - s * s / (2 * drain_steps))

    return n_free, particle_steps, n_total, cost


@pytest.mark.parametrize("t_frac", [0.13, 0.3, 0.5])
def test_eta_follows_the_work_left_not_the_steps_left(t_frac):
    n_free, psteps, n_total, cost = draining_run()
    est = EtaEstimator()
    now = int(t_frac * n_total)
    for step in range(0, now + 1, 1000):
        est.update(cost * psteps(step), int(psteps(step)), step, int(n_free(step)))
    seconds, work, c = est.estimate(n_total)
    true_left = cost * (psteps(n_total) - psteps(now))
    elapsed = cost * psteps(now)
    constant_per_step = elapsed * (n_total - now) / now  # the old estimate
    assert math.isclose(c, cost, rel_tol=1e-3)
    assert math.isclose(seconds, true_left, rel_tol=0.02), (seconds, true_left)
    assert constant_per_step > 1.5 * true_left  # what the log used to say


def test_eta_unknown_without_two_points_and_zero_when_empty():
    est = EtaEstimator()
    est.update(0.0, 0, 0, 100)
    assert math.isnan(est.estimate(1000)[0])
    est.update(1.0, 100, 10, 0)
    assert est.estimate(1000)[0] == 0.0
