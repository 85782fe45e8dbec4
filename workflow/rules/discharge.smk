# One DEM discharge run per (geometry, k_c, L, seed): retention, kinematics, contacts. With
# rebuild_intermediates false, a run file that exists is not made by this rule (a data release).


rule discharge:
    input:
        cell=get_cell,
    output:
        res("runs/{geometry}_kc{kc}_L{L}_seed{seed}.nc"),
    params:
        k_c=get_kc_si,
        settings=get_run_settings,
        run_config=get_run_config,
        checkpoint=res("checkpoints/{geometry}_kc{kc}_L{L}_seed{seed}.npz"),
        dump_dir=res("dumps/{geometry}_kc{kc}_L{L}_seed{seed}"),
    log:
        "logs/discharge/{geometry}_kc{kc}_L{L}_seed{seed}.log",
    benchmark:
        "benchmarks/discharge/{geometry}_kc{kc}_L{L}_seed{seed}.tsv"
    wildcard_constraints:
        # a committed run of a data release is a source file, never re-run (common.smk)
        geometry=discharge_geometry_regex(),
    threads: config["run"]["threads"]
    resources:
        runtime=estimate_discharge_runtime,
        mem_mb=estimate_memory_mb,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/discharge.py"
