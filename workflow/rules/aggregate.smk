# The sweep's two products, from every run of the config. Local rules: on a cluster they run
# where Snakemake runs (seconds of reading, no cluster job each).


rule aggregate_retention:
    input:
        runs=list_aggregated_runs(),
    output:
        res("retention.nc"),
    params:
        geometries=GEOMETRIES,
    log:
        "logs/aggregate/retention.log",
    benchmark:
        "benchmarks/aggregate/retention.tsv"
    localrule: True
    threads: 1
    resources:
        runtime=10,
        mem_mb=2000,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/aggregate_retention.py"


rule aggregate_kinematics:
    input:
        runs=list_aggregated_runs(),
    output:
        res("kinematics.nc"),
    params:
        geometries=GEOMETRIES,
    log:
        "logs/aggregate/kinematics.log",
    benchmark:
        "benchmarks/aggregate/kinematics.tsv"
    localrule: True
    threads: 1
    resources:
        runtime=10,
        mem_mb=4000,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/aggregate_kinematics.py"
