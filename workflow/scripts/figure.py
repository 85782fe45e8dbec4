"""Snakemake adapter: one figure (tpmsflow.plotting), chosen by the rule's name, as PNG and PDF."""

import logging

import matplotlib
from tpmsflow import integrity, plotting

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
matplotlib.rc_file(snakemake.input.rc)

PLOTS = {
    "figure_retention_vs_time": lambda ds, p: plotting.plot_retention_vs_time(ds, p.geometry),
    "figure_retention_by_geometry": lambda ds, p: plotting.plot_retention_by_geometry(ds, p.k_c),
    "figure_retention_vs_kc": lambda ds, p: plotting.plot_retention_vs_kc(ds),
    "figure_kinematics": lambda ds, p: plotting.plot_kinematics(ds, p.geometry, p.k_c),
    "figure_contact_histograms": lambda ds, p: plotting.plot_contact_histograms(ds, p.geometry, p.k_c),
}

fig = PLOTS[snakemake.rule](integrity.read_input(snakemake.input.data), snakemake.params)
plotting.save(fig, snakemake.output.png, snakemake.output.pdf)
logging.info("wrote %s and %s", snakemake.output.png, snakemake.output.pdf)
