"""The speed-vs-error study (issue 6): its plan, the exact early-stop replay, and the metrics."""

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tpmsflow import config as tconfig
from tpmsflow import params
from tpmsflow import speed_vs_error as sve
from tpmsflow.dem.scenes import lattice, synthetic_cell
from tpmsflow.discharge import run_discharge

ROOT = Path(__file__).resolve().parents[1]
D = params.D_PARTICLE  # [m]


@pytest.fixture(scope="module")
def default_config():
    return tconfig.load(ROOT / "config" / "config.yaml")


def test_plan_one_knob_at_a_time_with_finest_references(default_config):
    p = sve.plan(default_config)
    rows = {(k, str(v)): (label, ref, base) for k, v, label, ref, base in p.rows}
    refs = {k: str(v) for k, v, _l, ref, _b in p.rows if ref}
    assert refs == {"dt": "5e-07", "L_over_d": "40", "skin_over_d": "0.1",
                    "early_stop_window_t_star": "2.0", "early_stop_ke_ratio": "0.001",
                    "shell_rule": "level_set", "sleep_speed_over_sqrt_gd": "0"}
    # the default config's value of every knob is the one shared base setting
    for knob, (path, *_rest) in sve.KNOBS.items():
        v = default_config
        for key in path:
            v = v[key]
        assert rows[(knob, str(v))] == ("base", rows[(knob, str(v))][1], True)
    # early-stop settings cost no runs: they are cut from the one conservative run
    assert p.settings["base"].source == sve.EARLY_STOP_SOURCE
    assert p.settings["window0.25"].source == sve.EARLY_STOP_SOURCE
    assert p.settings[sve.EARLY_STOP_SOURCE].overrides == {"early_stop_window_t_star": 2.0,
                                                          "early_stop_ke_ratio": 0.001}
    assert sorted(p.runs()) == sorted(["early_stop_ref", "dt0.5us", "dt2us", "dt4us", "L20", "L40",
                                       "skin0.1", "shell_distance", "sleep0.01"])
    sleep = p.config_of(default_config, "sleep0.01")
    assert sleep["run"]["sleep_speed_over_sqrt_gd"] == 0.01
    assert p.config_of(default_config, "base")["run"]["sleep_speed_over_sqrt_gd"] == 0  # off
    # each setting's config differs from the base in its knob only
    base = p.config_of(default_config, "base")
    dt2 = p.config_of(default_config, "dt2us")
    assert dt2["run"]["dt"] == 2e-6 and base["run"]["dt"] == default_config["run"]["dt"]
    dt2["run"]["dt"] = base["run"]["dt"]
    assert dt2 == base
    assert base["run"]["time_unit"] == "t_star" and base["seeds"] == [1, 2, 3]
    # a setting's config is invalid only where its knob value is: the key is named
    bad = copy.deepcopy(default_config)
    bad["speed_vs_error"]["small"]["L_over_d"] = [8]  # a 4 d shell is not thinner than half the cell
    with pytest.raises(tconfig.ConfigError, match=r"setting 'L8'.*shell.thickness_over_d"):
        sve.plan(bad).config_of(bad, "L8")


def test_plan_adds_the_default_value_to_a_list_without_it(default_config):
    cfg = copy.deepcopy(default_config)
    cfg["speed_vs_error"]["small"]["dt"] = [5e-7, 2e-6]
    cfg["speed_vs_error"]["small"]["shell_rule"] = ["distance"]
    rows = [(k, v, label) for k, v, label, _r, _b in sve.plan(cfg).rows]
    assert [r for r in rows if r[0] == "dt"] == [("dt", 5e-7, "dt0.5us"), ("dt", 2e-6, "dt2us"),
                                                 ("dt", 1e-6, "base")]
    assert ("shell_rule", "level_set", "base") in rows


def _partly_trapped_cell(L):
    """A closed spherical shell of frozen spheres holding 27 powder particles, and 8 powder
    particles outside it that fall out through the bottom face."""
    inside = lattice(3, 1.05 * D)
    outside = lattice(2, 1.1 * D, centre=(0.3 * L, 0.3 * L, 0.2 * L))
    rng = np.random.default_rng(0)
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    shell = []
    for p in u * 3.0 * D:
        if all(np.linalg.norm(p - q) >= 0.7 * D for q in shell):
            shell.append(p)
    pos = np.concatenate([inside, outside, np.array(shell)])
    kind = np.r_[np.zeros(len(inside) + len(outside)), np.ones(len(shell))]
    return synthetic_cell(pos, kind, L)


def test_replayed_early_stop_is_the_real_early_stopped_run(settings_for):
    s = settings_for()
    s = s.replace(early_stop=True, duration=4.0 * params.time_scale(s.L))
    cell = _partly_trapped_cell(s.L)
    conservative = run_discharge(cell, s.replace(early_stop_window_t_star=1.2, early_stop_ke_ratio=1e-3),
                                 0.0, log=lambda m: None)
    assert conservative.attrs["stop_reason"] == "arrested"
    assert 0 < conservative["retention"].values[-1] < 1  # some left, some trapped
    for window, ke in ((0.3, 0.01), (0.6, 1e-3), (1.2, 1e-3)):
        real = run_discharge(cell, s.replace(early_stop_window_t_star=window, early_stop_ke_ratio=ke),
                             0.0, log=lambda m: None)
        replay = sve.replay_early_stop(conservative, window, ke)
        for name in ("retention", "n_inside", "n_evacuated", "kinetic_energy", "arrested",
                     "cumulative_particle_steps"):
            np.testing.assert_array_equal(replay[name].values, real[name].values, err_msg=name)
        assert int(replay["particle_steps"]) == real.attrs["particle_steps"]
        assert float(replay["arrested_t_star"]) == float(real["arrested_t_star"])
        assert replay.attrs["stop_reason"] == real.attrs["stop_reason"]
        assert 0 < float(replay["wall_time"]) <= float(conservative["wall_time"])
    short = sve.replay_early_stop(conservative, 0.3, 0.01)
    assert float(short["arrested_t_star"]) < float(conservative["arrested_t_star"])
    # a replay looser than its source cannot be made: refused, not silently wrong
    with pytest.raises(ValueError, match="more conservative"):
        sve.replay_early_stop(short, 1.2, 1e-3)


# --- metrics on synthetic runs with known answers ------------------------------------------------

def _fake_run(tau, t_grid, stop=None, wall=10.0):
    """A run whose retention falls linearly to 0 at t* = tau (t50* = tau / 2, t10* = 0.9 tau)."""
    L, d, dt = 30 * 45e-6, 45e-6, 1e-6
    T = params.time_scale(L)
    r = np.clip(1.0 - t_grid / tau, 0.0, 1.0)
    n0 = 10000
    n_in = np.rint(r * n0).astype(np.int64)
    steps = np.rint(t_grid * T / dt).astype(np.int64)
    ds = xr.Dataset(
        {"retention": ("time", n_in / n0), "n_inside": ("time", n_in), "n_evacuated": ("time", n0 - n_in),
         "kinetic_energy": ("time", np.full(len(t_grid), 1.0)),  # never below a threshold: no stop
         "elapsed_wall_time": ("time", wall * t_grid / t_grid[-1]),
         "cumulative_particle_steps": ("time", steps * 100),
         "arrested": ("time", np.zeros(len(t_grid), np.int8)),
         "n_powder_initial": ((), n0), "wall_time": ((), wall)},
        coords={"time": ("time", steps * dt), "t_star": ("time", steps * dt / T)},
        attrs={"settings": json.dumps({"d": d, "dt": dt, "L": L, "density": 7980.0}),
               "particle_steps": int(steps[-1] * 100)},
    )
    return ds


def test_collect_measures_known_errors_and_noise(default_config):
    cfg = copy.deepcopy(default_config)
    st = cfg["speed_vs_error"]
    st.update(geometries=["schwarz_p"], k_c=[0], seeds=[1, 2, 3], duration_t_star=4.0,
              sample_interval_t_star=0.05)
    st["small"] = dict(dt=[5e-7, 1e-6], L_over_d=[30], skin_over_d=[0.15],
                       early_stop_window_t_star=[0.5], early_stop_ke_ratio=[0.01],
                       shell_rule=["level_set"], sleep_speed_over_sqrt_gd=[0])
    cfg = tconfig.validate(cfg)
    p = sve.plan(cfg)
    grid = np.arange(81) * 0.05
    # reference (dt = 0.5 us): tau = 2.0 +- 0.1 over seeds; base (dt = 1 us, replayed from the
    # early-stop source, which never stops here): tau shifted by 0.3
    taus = {"dt0.5us": [1.9, 2.0, 2.1], sve.EARLY_STOP_SOURCE: [2.2, 2.3, 2.4]}
    walls = {"dt0.5us": 20.0, sve.EARLY_STOP_SOURCE: 10.0}
    runs = {(lab, "schwarz_p", "0", s): _fake_run(taus[lab][i], grid, wall=walls[lab])
            for lab in taus for i, s in enumerate([1, 2, 3])}
    ds = sve.collect(p, {k: k for k in runs}, open_run=lambda key: runs[key])
    row = [i for i, (k, v, *_r) in enumerate(p.rows) if k == "dt" and v == 1e-6][0]
    err = lambda m: float(ds[f"{m}_error"].values[row, 0, 0])
    noise = lambda m: float(ds[f"{m}_noise"].values[row, 0, 0])
    assert err("t50_star") == pytest.approx(0.15, abs=2e-3)  # 0.5 x 0.3 (counts rounded to 1e-4)
    assert err("t10_star") == pytest.approx(0.27, abs=2e-3)  # 0.9 x 0.3
    assert err("final_retention") == 0.0  # both empty at t* = 4
    s50 = 0.05  # std over seeds of t50 = tau / 2
    assert noise("t50_star") == pytest.approx(2 * math.sqrt(2 / 3) * s50, rel=1e-2)
    assert ds["t50_star_within_noise"].values[row, 0, 0] == 0  # 0.15 > 0.082
    # L2 distance of the mean curves: r_a - r_b = t (1/2.0 - 1/2.3) where both are in (0, 1)
    ra = np.clip(1 - grid[None] / np.array(taus["dt0.5us"])[:, None], 0, 1).mean(0)
    rb = np.clip(1 - grid[None] / np.array(taus[sve.EARLY_STOP_SOURCE])[:, None], 0, 1).mean(0)
    assert err("l2_distance") == pytest.approx(np.sqrt(np.mean((ra - rb) ** 2)), abs=2e-4)
    # the reference row has zero error, and the costs are the sums of the runs; the replayed base
    # stops ("empty") at the first sample with no powder, t* = tau, so its cost is the source's
    # elapsed wall time there (the fake clock runs 10 s over 4 t*)
    ref_row = [i for i, r in enumerate(p.rows) if r[0] == "dt" and r[3]][0]
    assert float(ds["t50_star_error"].values[ref_row, 0, 0]) == 0.0
    base_wall = sum(10.0 * t / 4.0 for t in taus[sve.EARLY_STOP_SOURCE])
    assert float(ds["setting_wall_time"].sel(setting="base")) == pytest.approx(base_wall, rel=1e-6)
    assert float(ds["speedup_vs_reference"].values[row]) == pytest.approx(60.0 / base_wall, rel=1e-6)
    text = sve.markdown(ds)
    assert "| dt | 1 µs | D |" in text and "| dt | 0.5 µs | R |" in text
