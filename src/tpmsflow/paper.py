"""The numbers the study tpmsflow reproduces states in its text, to set ours beside them.

The study: *gravity-driven evacuation of trapped powder from TPMS unit cells* (LIGGGHTS DEM,
monodisperse 45 µm 316L spheres, L = 100 d, level-set shell 4 d thick, 0.25 s at Δt = 1 µs;
docs/model.md gives the model and the full reference). Only what its text states is here: values
read off its figures are not. Retentions are fractions [1] at the end of the run, t* = 8.25.
"""

from __future__ import annotations

from . import params

#: cube edge of the study's cells [1, in units of d]
L_OVER_D = params.L_OVER_D_PAPER

#: final retention [1] at t* = 8.25 stated in the text, by (geometry, k_c [kJ m-3])
FINAL_RETENTION = {
    ("schwarz_p", 0): 0.0031, ("gyroid", 0): 0.0079, ("diamond", 0): 0.0084,
    ("i2y", 0): 0.0265, ("iwp", 0): 0.0459, ("frd", 0): 0.0513,
    ("schwarz_p", 35): 0.0410, ("iwp", 35): 0.151, ("gyroid", 35): 0.222,
}

#: lower bounds stated in the text: final retention [1] above this, by (geometry, k_c [kJ m-3])
FINAL_RETENTION_ABOVE = {
    ("diamond", 35): 0.5, ("frd", 35): 0.5, ("i2y", 35): 0.5,
    ("schwarz_p", 39): 0.9, ("schwarz_p", 40): 0.9, ("schwarz_p", 45): 0.9,
}

#: upper bounds stated in the text (cohesionless Schwarz-P, Gyroid, Diamond keep "less than 1 %")
FINAL_RETENTION_BELOW = {("schwarz_p", 0): 0.01, ("gyroid", 0): 0.01, ("diamond", 0): 0.01}

#: other statements of the text, each with the value it gives
STATEMENTS = {
    "t10_star_schwarz_p_cohesionless": (2.5, "Schwarz-P, k_c = 0-25 kJ m-3: the 10 % retention point at t* = 2.5"),
    "onset_t_star_schwarz_p": ({35: 2.0, 37: 3.0, 38: 5.0},
                               "Schwarz-P: onset of the rapid discharge delayed from t* = 2 to 3 to 5 as k_c goes 35, 37, 38"),
    "gyroid_dynamics_before_t_star": (2.0, "Gyroid: at every k_c, retention near its final value by t* = 2"),
    "peak_speed": ({"schwarz_p": 0.67, "gyroid": 0.93},
                   "largest |v_z|/sqrt(2 g L) on the y = 0 plane (Gyroid's 0.93 is 38.8 % above Schwarz-P's)"),
    "max_overlap_cohesionless": (0.014, "cohesionless: largest overlap about 1.4 % of d (force ~700 F_g)"),
    "max_overlap_cohesive": (0.03, "k_c = 35 kJ m-3: overlaps peak near 0.5 % of d and never exceed 3 %"),
    "powder_count": (5e5, "about 5 x 10^5 powder particles per cell"),
}

#: ordering of the geometries by final retention stated in the text (lowest first)
ORDER = {
    0: ["schwarz_p", "gyroid", "diamond", "i2y", "iwp", "frd"],
    35: ["schwarz_p", "iwp", "gyroid"],  # then diamond, frd, i2y, all above 50 %
}


def _key(geometry: str, k_c_kj: float):
    k = float(k_c_kj)
    return (geometry, int(round(k))) if abs(k - round(k)) < 1e-9 else (geometry, k)


def statements_of_final(geometry: str, k_c_kj: float) -> list:
    """Every statement of the text on the final retention of one case: ``("=", v)``,
    ``(">", v)``, ``("<", v)`` (a value, then bounds)."""
    key = _key(geometry, k_c_kj)
    out = []
    for op, table in (("=", FINAL_RETENTION), (">", FINAL_RETENTION_ABOVE), ("<", FINAL_RETENTION_BELOW)):
        if key in table:
            out.append((op, table[key]))
    return out


def stated_final(geometry: str, k_c_kj: float):
    """The first of :func:`statements_of_final` (a value before a bound), or None."""
    found = statements_of_final(geometry, k_c_kj)
    return found[0] if found else None
