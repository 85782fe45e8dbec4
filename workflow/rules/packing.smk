# A random packing of the cube at solid fraction phi, shared by every geometry and k_c.


rule packing:
    output:
        res("packings/L{L}_seed{seed}.nc"),
    params:
        L=get_cell_length,
        d=config["particle"]["diameter"],
        phi=config["particle"]["phi"],
        seed=get_seed,
    log:
        "logs/packing/L{L}_seed{seed}.log",
    benchmark:
        "benchmarks/packing/L{L}_seed{seed}.tsv"
    threads: 2
    resources:
        runtime=60,
        mem_mb=estimate_memory_mb,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/packing.py"
