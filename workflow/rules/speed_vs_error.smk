# The speed-vs-error study (tpmsflow.speed_vs_error): one knob at a time away from the default
# config, every case and seed; `snakemake --cores 2 speed_vs_error`. Packings and cells are the
# sweep's own files (shared where L, seed and shell rule agree).


rule sve_discharge:
    input:
        cell=sve_cell,
    output:
        res("speed_vs_error/runs/{setting}/{geometry}_kc{kc}_seed{seed}.nc"),
    params:
        k_c=lambda w: kc_to_si(float(w.kc)),
        settings=sve_settings,
        run_config=sve_run_config,
        checkpoint=res(
            "checkpoints/speed_vs_error/{setting}/{geometry}_kc{kc}_seed{seed}.npz"
        ),
        dump_dir=res("dumps/speed_vs_error/{setting}/{geometry}_kc{kc}_seed{seed}"),
    log:
        "logs/speed_vs_error/{setting}/{geometry}_kc{kc}_seed{seed}.log",
    benchmark:
        "benchmarks/speed_vs_error/{setting}/{geometry}_kc{kc}_seed{seed}.tsv"
    threads: 1  # one run per core: the study's wall times are single-thread times
    resources:
        runtime=estimate_discharge_runtime,
        mem_mb=estimate_memory_mb,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/discharge.py"


rule speed_vs_error:
    input:
        runs=list(SVE.run_files().values()),
    output:
        nc=res("speed_vs_error.nc"),
        md=res("speed_vs_error.md"),
        png=res("speed_vs_error.png"),
        pdf=res("speed_vs_error.pdf"),
    params:
        config={k: v for k, v in config.items()},
    log:
        "logs/speed_vs_error/aggregate.log",
    localrule: True
    threads: 1
    resources:
        runtime=10,
        mem_mb=2000,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/speed_vs_error.py"
