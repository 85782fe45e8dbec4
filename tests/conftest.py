"""Fixtures shared by the test modules of tests/ (and open to tests/dem/): the run settings of
the small test config, a discharge run on a stand-in engine, and a written-out rotation matrix.

Test modules take these as fixtures, never by importing this file or one another. The scenes
and cells they share are :mod:`tpmsflow.dem.scenes`; the engine tests' own fixtures are in
tests/dem/conftest.py.

The stand-in engine of :func:`fake_run` honours the engine contract of docs/interfaces.md:
particles leave through the bottom face at a prescribed rate, so retention curves, crossing
times and early stops are known (fast, no DEM physics).
"""

from __future__ import annotations

import math
import types
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tpmsflow import config as tconfig
from tpmsflow import discharge, params
from tpmsflow.config import run_settings, validate

ROOT = Path(__file__).resolve().parents[1]
D = params.D_PARTICLE


def _settings_for(cfg_overrides=None):
    """The run settings of the small test config (.test/config.yaml, L = 12 d, 1.2 t*,
    samples every 0.1 t*, no early stop, 1 thread)."""
    cfg = tconfig.load(ROOT / ".test" / "config.yaml")
    cfg["L_over_d"] = 12
    cfg["run"]["duration"] = 1.2
    cfg["run"]["sample_interval"] = 0.1
    cfg["early_stop"]["enabled"] = False
    cfg["snapshots_t_star"] = [0.3, 0.9]
    s = tconfig.run_settings(cfg)
    return s.replace(threads=1, progress_interval=1e9)


class FakeSimulation:
    """Drains ``rate`` particles per step (fractional accumulation) out of the -z face until ``floor``."""

    def __init__(self, state, box_lo, box_hi, material, dt, gravity, skin=None, max_overlap=0.15, n_threads=None):
        self.state, self.dt, self.k_c = state, dt, material.cohesion
        free = state["kind"] == 0
        self.ids = np.nonzero(free)[0]
        self.n_initial_free = int(free.sum())
        self.rate = 0.2 if self.k_c == 0 else 0.1
        self.floor = 0 if self.k_c == 0 else int(0.4 * self.n_initial_free)
        self.step, self.particle_steps, self.rebuilds, self._acc = 0, 0, 0, 0.0
        self.n_evacuated, self._exit_time = 0, []

    time = property(lambda self: self.step * self.dt)
    n_inside = property(lambda self: self.n_initial_free - self.n_evacuated)
    n_free = n_inside

    def run(self, n_steps, callback=None, every=0):
        for _ in range(n_steps):
            self.particle_steps += self.n_inside
            self.step += 1
            self._acc += self.rate
            while self._acc >= 1 and self.n_inside > self.floor:
                self._acc -= 1
                self.n_evacuated += 1
                self._exit_time.append(self.time)
            if callback is not None and every and self.step % every == 0:
                callback(self)

    def kinetic_energy(self):
        moving = self.n_inside > self.floor
        return 1e-12 * self.n_inside if moving else 0.0

    def max_overlap(self):
        return 0.004 * D

    def snapshot(self):
        ids = self.ids[self.n_evacuated:]
        pos = self.state["position"][ids]
        vel = np.zeros_like(pos)
        vel[:, 2] = -0.05 if self.n_inside > self.floor else 0.0
        return {"id": ids, "position": pos, "velocity": vel}

    def contacts(self):
        n = self.n_inside
        rng = np.random.default_rng(self.step)
        return {"i_id": np.arange(n), "j_id": np.arange(n), "overlap": rng.uniform(0, 0.02 * D, n),
                "normal_force": rng.uniform(0, 1e-7, n), "total_force": rng.uniform(0, 1e-7, n),
                "j_frozen": np.zeros(n, bool)}

    def exits_per_face(self):
        return np.array([0, 0, 0, 0, self.n_evacuated, 0])


FAKE_ENGINE = types.SimpleNamespace(
    FREE=0, FROZEN=1, Simulation=FakeSimulation,
    Material=lambda **kw: types.SimpleNamespace(**kw),
    make_state=lambda position, radius, kind=None, density=7980.0: {"position": position, "radius": radius, "kind": kind},
)


def fake_cell(geometry="schwarz_p", seed=1, L_over_d=12, n=600):
    L = L_over_d * D
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-L / 2, L / 2, (n, 3))
    kind = (rng.random(n) < 0.3).astype(np.int8)
    ds = xr.Dataset(
        {"position": (("particle", "axis"), pos), "radius": ("particle", np.full(n, D / 2)), "kind": ("particle", kind)},
        coords={"axis": ["x", "y", "z"]},
    )
    ds.attrs.update(geometry=geometry, seed=seed, L=L, d=D, shell_rule="level_set", shell_thickness=4 * D, side="negative")
    return ds


def _small_config(**run):
    cfg = {"L_over_d": 12, "k_c": [0, 35], "run": {"time_unit": "t_star", "duration": 0.4, "sample_interval": 0.02, **run},
           "snapshots_t_star": [0.05, 0.2, 0.35], "early_stop": {"window_t_star": 0.05}}
    return validate(cfg)


def _fake_run(geometry="schwarz_p", k_c_kj=0.0, seed=1, cfg=None):
    cfg = cfg or _small_config()
    settings = run_settings(cfg)
    return discharge.run_discharge(fake_cell(geometry, seed), settings, k_c_kj * 1e3, engine=FAKE_ENGINE,
                                   log=lambda s: None, config=cfg)


@pytest.fixture(scope="session")
def settings_for():
    """``settings_for()``: the run settings (a frozen ``RunSettings``) of the small test config
    (.test/config.yaml with L = 12 d, 1.2 t*, samples every 0.1 t*, no early stop, 1 thread)."""
    return _settings_for


@pytest.fixture(scope="session")
def small_config():
    """``small_config(**run)``: the validated config of the stand-in runs (L = 12 d, k_c 0 and
    35 kJ m-3, 0.4 t* sampled every 0.02 t*), ``run`` overriding its run section."""
    return _small_config


@pytest.fixture(scope="session")
def fake_run():
    """``fake_run(geometry="schwarz_p", k_c_kj=0.0, seed=1, cfg=None)``: the run dataset of
    :func:`tpmsflow.discharge.run_discharge` on the stand-in engine (a random cell of 600
    spheres, k_c in kJ m-3, ``cfg`` default ``small_config()``)."""
    return _fake_run


def _rotation_matrix(n, theta):
    """Active rotation by theta [rad] about the unit vector n, written out element by element
    (not Rodrigues' vector form, which tpmsflow.frame uses)."""
    x, y, z = n
    c, s, C = math.cos(theta), math.sin(theta), 1 - math.cos(theta)
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


@pytest.fixture(scope="session")
def rotation_matrix():
    """``rotation_matrix(n, theta)``: the (3, 3) active rotation by theta [rad] about unit n."""
    return _rotation_matrix
