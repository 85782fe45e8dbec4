# Freeze the shell around the TPMS surface, delete the far side: the carved cell.


rule carve:
    input:
        packing=res("packings/L{L}_seed{seed}.nc"),
    output:
        res("cells/{geometry}_L{L}_seed{seed}_{shell}.nc"),
    params:
        geometry="{geometry}",
        rule="{shell}",
        thickness=get_shell_thickness,
        side=config["shell"]["side"],
    log:
        "logs/carve/{geometry}_L{L}_seed{seed}_{shell}.log",
    benchmark:
        "benchmarks/carve/{geometry}_L{L}_seed{seed}_{shell}.tsv"
    threads: 1
    resources:
        runtime=30,
        mem_mb=estimate_memory_mb,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/carve.py"
