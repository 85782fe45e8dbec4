"""The cell's rigid motion as the engine's frame table (tpmsflow.frame), against closed forms."""

import math

import numpy as np
import pytest

from tpmsflow import params
from tpmsflow.frame import N_FRAME, REVERSAL_RAMP, Rotation, Vibration, unit_axis

G = params.GRAVITY


def test_gamma_and_amplitude_convert_both_ways():
    v = Vibration.from_gamma("z", 2.5, 120.0)
    assert v.gamma == pytest.approx(2.5, rel=1e-12)
    assert v.amplitude == pytest.approx(2.5 * G / (2 * math.pi * 120.0) ** 2, rel=1e-12)
    assert v.peak_velocity == pytest.approx(v.amplitude * 2 * math.pi * 120.0)
    assert Vibration("z", 1e-4, 50.0).gamma == pytest.approx(1e-4 * (100 * math.pi) ** 2 / G)


def test_vibration_table_is_gravity_less_the_cell_acceleration():
    v = Vibration((1.0, 0.0, 1.0), 3e-5, 80.0, phase=0.3)
    t = np.linspace(0.0, 0.05, 1001)
    tab = v.table(t)
    assert tab.shape == (t.size, N_FRAME)
    # the cell's acceleration by differentiating its displacement twice (central differences)
    h = 1e-6
    acc = (v.displacement(t + h) - 2 * v.displacement(t) + v.displacement(t - h)) / h**2
    np.testing.assert_allclose(tab[:, :3], np.array([0.0, 0.0, -G]) - acc, atol=1e-4 * G)
    assert np.all(tab[:, 3:] == 0.0)
    assert np.allclose(np.asarray(v.axis), np.array([1.0, 0.0, 1.0]) / math.sqrt(2))


def test_zero_amplitude_is_gravity_exactly():
    tab = Vibration("z", 0.0, 100.0).table(np.linspace(0, 1, 101))
    assert np.array_equal(tab[:, :3], np.tile([0.0, 0.0, -G], (101, 1)))


def test_steady_rotation_turns_gravity_into_the_cell_frame(rotation_matrix):
    n = unit_axis((1.0, 2.0, 0.5))
    r = Rotation(n, 4.0)
    t = np.linspace(0.0, 2.0, 57)
    tab = r.table(t)
    for k, tk in enumerate(t):
        expect = rotation_matrix(n, 4.0 * tk).T @ np.array([0.0, 0.0, -G])
        np.testing.assert_allclose(tab[k, :3], expect, atol=1e-12 * G)
        np.testing.assert_allclose(tab[k, 3:6], 4.0 * n, rtol=1e-15)
    assert np.all(tab[:, 6:] == 0.0)
    # gravity's component along the axis never changes
    np.testing.assert_allclose(tab[:, :3] @ n, -G * n[2], rtol=1e-12)


def test_reversal_ramps_omega_and_the_angle_is_its_integral():
    r = Rotation("y", 5.0, reversal_period=0.2)
    t = np.linspace(0.0, 1.0, 400_001)
    tab = r.table(t)
    om = tab[:, 4]
    assert om.max() == pytest.approx(5.0) and om.min() == pytest.approx(-5.0)
    # the sense reverses once per period, ramping over REVERSAL_RAMP of it
    ramp = np.abs(om) < 5.0 - 1e-9
    assert ramp.mean() == pytest.approx(REVERSAL_RAMP, abs=1e-3)
    # dΩ/dt integrates to Ω (trapezoids: each kink of the ramp costs up to dt x 1000 s-2), and
    # Ω to the angle
    dt = np.diff(t)
    np.testing.assert_allclose(om[0] + np.concatenate([[0], np.cumsum(0.5 * (tab[1:, 7] + tab[:-1, 7]) * dt)]),
                               om, atol=2e-2)
    theta = np.concatenate([[0], np.cumsum(0.5 * (om[1:] + om[:-1]) * dt)])
    np.testing.assert_allclose(r.angle(t), theta, atol=1e-8)


@pytest.mark.parametrize("bad, match", [((0, 0, 0), "non-zero"), ("w", "not one of"),
                                        ((1.0, float("nan"), 0), "non-zero")])
def test_bad_axes_are_named(bad, match):
    with pytest.raises(ValueError, match=match):
        Rotation(bad, 1.0)


def test_bad_values_are_named():
    with pytest.raises(ValueError, match="amplitude = -1"):
        Vibration("z", -1.0, 10.0)
    with pytest.raises(ValueError, match="reversal_period = 0"):
        Rotation("z", 1.0, reversal_period=0.0)
    with pytest.raises(ValueError, match="frequency = 0"):
        Vibration.from_gamma("z", 2.0, 0.0)
