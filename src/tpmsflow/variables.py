"""The one registry of variable metadata: every variable and coordinate the project writes.

Each entry maps a NetCDF name to its CF ``units`` (UDUNITS strings, ``"1"`` for dimensionless and
for counts) and ``long_name``. :func:`annotate` stamps these onto a Dataset and refuses a name that
is not registered, so a new variable cannot slip into a product without metadata.
"""

from __future__ import annotations

from types import MappingProxyType

import xarray as xr

_R = {
    # --- sweep coordinates -------------------------------------------------------------------
    "geometry": ("1", "TPMS geometry"),
    "k_c": ("J m-3", "SJKR cohesion energy density"),
    "seed": ("1", "packing seed"),
    "L": ("m", "cube edge length"),
    "d": ("m", "particle diameter"),
    # --- time axis -----------------------------------------------------------------------------
    "time": ("s", "simulated time"),
    "t_star": ("1", "normalised time t / sqrt(2 L / g)"),
    "face": ("1", "cube face (-x, +x, -y, +y, -z, +z)"),
    # --- per-sample series ---------------------------------------------------------------------
    "retention": ("1", "fraction of the initial powder still inside the cell"),
    "n_inside": ("1", "number of powder particles inside the cell"),
    "n_evacuated": ("1", "number of powder particles evacuated through any face"),
    "n_powder_initial": ("1", "number of powder particles at t = 0"),
    "n_shell": ("1", "number of frozen shell particles"),
    "exits": ("1", "cumulative number of powder particles evacuated through each face"),
    "kinetic_energy": ("J", "translational + rotational kinetic energy of the powder inside"),
    "max_overlap": ("m", "largest contact overlap at the sample"),
    "max_overlap_over_d": ("1", "largest contact overlap at the sample over particle diameter"),
    "elapsed_wall_time": ("s", "wall-clock time elapsed in the run when the sample was taken (filled samples: at the early stop)"),
    "cumulative_particle_steps": ("1", "free particle-steps integrated up to the sample (filled samples: up to the early stop)"),
    "arrested": ("1", "sample filled with the final state after an early stop (1) or simulated (0)"),
    # --- snapshots -----------------------------------------------------------------------------
    "snapshot": ("1", "requested normalised time t* of the snapshot"),
    "snapshot_time": ("s", "simulated time at which the snapshot was taken"),
    "snapshot_arrested": ("1", "snapshot taken from the final state after an early stop (1) or not (0)"),
    "slab_count": ("1", "number of free particles in the mid-plane slab |y| < d/2"),
    "slab_x": ("m", "x position of free particles in the mid-plane slab |y| < d/2"),
    "slab_z": ("m", "z position of free particles in the mid-plane slab |y| < d/2"),
    "slab_vz": ("m s-1", "vertical velocity v_z of free particles in the mid-plane slab |y| < d/2"),
    "shell_slab_x": ("m", "x position of shell particles in the mid-plane slab |y| < d/2"),
    "shell_slab_z": ("m", "z position of shell particles in the mid-plane slab |y| < d/2"),
    "n_contacts": ("1", "number of contacts at the snapshot"),
    "overlap_bin": ("1", "centre of the contact overlap bin, delta / d"),
    "overlap_bin_bounds": ("1", "edges of the contact overlap bin, delta / d"),
    "force_bin": ("1", "centre of the contact force bin, |F| / F_g"),
    "force_bin_bounds": ("1", "edges of the contact force bin, |F| / F_g"),
    "overlap_hist": ("1", "number of contacts per overlap bin"),
    "force_hist": ("1", "number of contacts per contact force bin"),
    "overlap_overflow": ("1", "number of contacts beyond the last overlap bin"),
    "force_overflow": ("1", "number of contacts beyond the last contact force bin"),
    # --- aggregated ----------------------------------------------------------------------------
    "retention_mean": ("1", "retention, mean over packing seeds"),
    "retention_std": ("1", "retention, sample standard deviation over packing seeds"),
    "final_retention": ("1", "retention at the end of the run"),
    "final_retention_mean": ("1", "retention at the end of the run, mean over packing seeds"),
    "final_retention_std": ("1", "retention at the end of the run, sample standard deviation over packing seeds"),
    "t50_star": ("1", "normalised time at which retention first falls to 0.5"),
    "t50_star_mean": ("1", "normalised time at which retention first falls to 0.5, mean over packing seeds"),
    "t50_star_std": ("1", "normalised time at which retention first falls to 0.5, sample standard deviation over packing seeds"),
    "t10_star": ("1", "normalised time at which retention first falls to 0.1"),
    "t10_star_mean": ("1", "normalised time at which retention first falls to 0.1, mean over packing seeds"),
    "t10_star_std": ("1", "normalised time at which retention first falls to 0.1, sample standard deviation over packing seeds"),
    "arrested_t_star": ("1", "normalised time of the early stop (NaN if the run was not stopped)"),
    "wall_time": ("s", "wall-clock time of the discharge run"),
    "particle_steps_per_s": ("s-1", "free particle-steps integrated per second of wall time"),
    # --- speed-vs-error study (tpmsflow.speed_vs_error) ----------------------------------------
    "setting": ("1", "label of the study setting (one knob away from the default config)"),
    "replayed": ("1", "setting cut from the conservative early-stop run (1) or run on its own (0)"),
    "particle_steps": ("1", "free particle-steps integrated in the run"),
    "row": ("1", "row of the study table: one (knob, value)"),
    "knob": ("1", "fidelity knob varied in this row"),
    "value": ("1", "value of the knob in this row (dt in s)"),
    "row_setting": ("1", "setting label of the row"),
    "row_reference": ("1", "setting label of the row's reference (the knob's finest value)"),
    "is_reference": ("1", "row is its knob's reference (1) or not (0)"),
    "is_default": ("1", "row is the default config's value of its knob (1) or not (0)"),
    "setting_wall_time": ("s", "wall-clock time of all runs of the setting, summed"),
    "setting_particle_steps": ("1", "free particle-steps of all runs of the setting, summed"),
    "setting_particle_steps_per_s": ("s-1", "free particle-steps per second of wall time over all runs of the setting"),
    "speedup_vs_reference": ("1", "wall time of the knob's reference setting over that of the row's setting"),
    "speedup_vs_default": ("1", "wall time of the default setting over that of the row's setting"),
    "t50_star_error": ("1", "absolute difference of the seed means of t50* from the reference's"),
    "t50_star_noise": ("1", "noise floor of t50*: 2 sqrt(2/n) x the reference's seed-to-seed standard deviation"),
    "t50_star_within_noise": ("1", "t50* error within the noise floor (1) or not (0)"),
    "t10_star_error": ("1", "absolute difference of the seed means of t10* from the reference's"),
    "t10_star_noise": ("1", "noise floor of t10*: 2 sqrt(2/n) x the reference's seed-to-seed standard deviation"),
    "t10_star_within_noise": ("1", "t10* error within the noise floor (1) or not (0)"),
    "final_retention_error": ("1", "absolute difference of the seed means of final retention from the reference's"),
    "final_retention_noise": ("1", "noise floor of final retention: 2 sqrt(2/n) x the reference's seed-to-seed standard deviation"),
    "final_retention_within_noise": ("1", "final retention error within the noise floor (1) or not (0)"),
    "l2_distance_error": ("1", "L2 distance (RMS over the t* grid) of the seed-mean retention curve from the reference's"),
    "l2_distance_noise": ("1", "noise floor of retention curve (RMS over t*): 2 sqrt(2/n) x the reference's seed-to-seed standard deviation"),
    "l2_distance_within_noise": ("1", "retention curve (RMS over t*) error within the noise floor (1) or not (0)"),
}

#: name -> {"units": ..., "long_name": ...}, read-only
REGISTRY = MappingProxyType({k: MappingProxyType({"units": u, "long_name": n}) for k, (u, n) in _R.items()})


def attrs(name: str) -> dict:
    """The registered ``units`` and ``long_name`` of ``name``; ``KeyError`` naming it if unknown."""
    try:
        entry = REGISTRY[name]
    except KeyError:
        raise KeyError(f"variable {name!r} is not in tpmsflow.variables.REGISTRY; register its units and long_name") from None
    return dict(entry)


def annotate(ds: xr.Dataset) -> xr.Dataset:
    """Stamp registered ``units``/``long_name`` onto every variable and coordinate of ``ds`` (in place).

    Returns ``ds``. Raises ``KeyError`` for a name missing from the registry.
    """
    for name in list(ds.variables):
        meta = attrs(str(name))
        ds[name].attrs.update(meta)
    return ds


def missing_metadata(ds: xr.Dataset) -> list[str]:
    """Names of variables/coordinates of ``ds`` lacking a non-empty ``units`` or ``long_name``."""
    return [
        str(n) for n, v in ds.variables.items()
        if not str(v.attrs.get("units", "")).strip() or not str(v.attrs.get("long_name", "")).strip()
    ]
