# tpmsflow: gravity discharge of powder out of TPMS unit cells, swept over geometry and k_c.
#
#   packing (L, seed) -> carve (geometry, L, seed, shell rule) -> discharge (geometry, k_c, L, seed)
#   -> aggregate (retention.nc, kinematics.nc) -> figures (results/figures/*.png, *.pdf)
#
# Default sweep: `snakemake --cores 2`; full study: `--configfile config/paper.yaml`;
# on a cluster: `--profile profiles/slurm`. What each fidelity knob costs and changes:
# `snakemake --cores 2 speed_vs_error` (results/speed_vs_error.{nc,md,png}). The config is checked against
# the package's schema (src/tpmsflow/schemas/config.schema.yaml) before any job runs.

from snakemake.utils import min_version

from tpmsflow.config import validate
from snakemake.logging import logger
from tpmsflow.integrity import set_aside_damaged

min_version("8.0")


configfile: "config/config.yaml"


validate(config)


include: "workflow/rules/common.smk"


# a damaged packing, cell or run file (truncated, failing its checksums, NaN, another L) is moved
# to <name>.corrupt with a message naming it, so that this invocation re-runs its producer
# (tpmsflow.integrity); jobs on a cluster node skip it (they check their own inputs)
if workflow.is_main_process:
    set_aside_damaged(d=config["particle"]["diameter"], log=logger.warning)


wildcard_constraints:
    geometry="|".join(ALL_GEOMETRIES),
    kc="|".join(re.escape(k) for k in ALL_KC),
    L="|".join(re.escape(v) for v in ALL_L),
    seed="|".join(ALL_SEEDS),
    shell="|".join(ALL_SHELLS),
    setting="|".join(re.escape(s) for s in SVE_RUNS),


# every file of the sweep is a target, so a deleted intermediate (one run, one cell) is re-made
# (packings and cells only with rebuild_intermediates: a data release commits runs without them)
rule all:
    default_target: True
    input:
        list_intermediates(),
        list_runs(),
        res("retention.nc"),
        res("kinematics.nc"),
        list_figures(),


rule packings:
    input:
        list_packings(),


rule cells:
    input:
        list_cells(),


rule runs:
    input:
        list_runs(),


rule products:
    input:
        res("retention.nc"),
        res("kinematics.nc"),


rule figures:
    input:
        list_figures(),


include: "workflow/rules/packing.smk"
include: "workflow/rules/carve.smk"
include: "workflow/rules/discharge.smk"
include: "workflow/rules/aggregate.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/speed_vs_error.smk"
