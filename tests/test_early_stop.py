"""Early stop ends both extreme cells correctly (issue 6's hard cases at the workflow level):
a cell every powder particle leaves ("empty") and a closed shell none can leave ("arrested")."""

import numpy as np
import pytest

from tpmsflow import params
from tpmsflow.dem.scenes import lattice, synthetic_cell
from tpmsflow.discharge import make_simulation, run_discharge

D = 45e-6


def test_cell_that_empties_stops_as_empty(settings_for):
    s = settings_for()
    s = s.replace(early_stop=True, duration=3.0 * (2 * s.L / 9.81) ** 0.5)
    pos = lattice(4, 1.2 * D, centre=(0, 0, -0.2 * s.L))  # no shell: everything falls out
    ds = run_discharge(synthetic_cell(pos, np.zeros(len(pos)), s.L), s, 0.0, log=lambda m: None)
    assert ds.attrs["stop_reason"] == "empty"
    assert ds["retention"].values[-1] == 0.0
    arrested = ds["arrested"].values
    assert arrested[-1] == 1 and arrested[0] == 0
    # the filled samples repeat the final state; the time axis is the full one
    k = int(np.argmax(arrested))
    assert np.all(ds["n_inside"].values[k:] == 0) and ds["t_star"].values[-1] > 2.9
    assert np.all(ds["n_inside"] + ds["n_evacuated"] == ds["n_powder_initial"])
    assert int(ds["exits"].values[-1, 4]) == len(pos)  # all through the bottom face


def closed_shell():
    """Powder (27 spheres) inside a closed spherical shell of frozen spheres: nothing can leave."""
    powder = lattice(3, 1.05 * D)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    shell = []
    for p in u * 3.0 * D:  # greedy non-overlapping points on a sphere of radius 3 d
        if all(np.linalg.norm(p - q) >= 0.7 * D for q in shell):
            shell.append(p)
    shell = np.array(shell)
    pos = np.concatenate([powder, shell])
    kind = np.r_[np.zeros(len(powder)), np.ones(len(shell))]
    return pos, kind


def test_closed_shell_stops_as_arrested(settings_for):
    s = settings_for()
    s = s.replace(early_stop=True, early_stop_window_t_star=0.3,
             duration=4.0 * (2 * s.L / 9.81) ** 0.5)
    pos, kind = closed_shell()
    ds = run_discharge(synthetic_cell(pos, kind, s.L), s, 0.0, log=lambda m: None)
    assert ds.attrs["stop_reason"] == "arrested"
    assert np.all(ds["retention"].values == 1.0)
    assert ds["arrested"].values[-1] == 1 and ds["arrested_t_star"] < 4.0
    assert np.isfinite(ds["kinetic_energy"].values).all()


def test_sleeping_option_reaches_the_engine(settings_for):
    """run.sleep_speed_over_sqrt_gd > 0 turns sleeping particles on in the discharge's engine
    (speed x sqrt(g d), window x t*); part of the arrested powder sleeps and the run still stops as
    arrested with everything retained."""
    s = settings_for()
    assert s.sleep_speed_over_sqrt_gd == 0  # off by default
    pos, kind = closed_shell()
    cell = synthetic_cell(pos, kind, s.L)
    assert make_simulation(cell, s, 0.0).sleep_steps == 0
    s = s.replace(early_stop=True, early_stop_window_t_star=0.3, sleep_speed_over_sqrt_gd=0.05,
             sleep_window_t_star=0.05, duration=4.0 * params.time_scale(s.L))
    sim = make_simulation(cell, s, 0.0)
    assert sim.sleep_speed == pytest.approx(0.05 * np.sqrt(params.GRAVITY * s.d), rel=1e-12)
    assert sim.sleep_steps == int(np.ceil(0.05 * params.time_scale(s.L) / s.dt - 1e-9))
    sim.run(int(2.0 * params.time_scale(s.L) / s.dt))
    assert sim.n_asleep > 0.3 * sim.n_free  # (12 of 27 when written)
    ds = run_discharge(cell, s, 0.0, log=lambda m: None)
    assert ds.attrs["stop_reason"] == "arrested" and np.all(ds["retention"].values == 1.0)
