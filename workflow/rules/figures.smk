# The paper's figures (docs/model.md §5), PNG and PDF, from the aggregated products. Local rules:
# on a cluster they run where Snakemake runs, not as a cluster job each.


rule figure_retention_vs_time:
    input:
        data=res("retention.nc"),
        rc=MATPLOTLIBRC,
    output:
        png=res("figures/retention_vs_time_{geometry}.png"),
        pdf=res("figures/retention_vs_time_{geometry}.pdf"),
    params:
        geometry="{geometry}",
    log:
        "logs/figures/retention_vs_time_{geometry}.log",
    benchmark:
        "benchmarks/figures/retention_vs_time_{geometry}.tsv"
    localrule: True
    threads: 1
    resources:
        runtime=5,
        mem_mb=1000,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/figure.py"


rule figure_retention_by_geometry:
    input:
        data=res("retention.nc"),
        rc=MATPLOTLIBRC,
    output:
        png=res("figures/retention_by_geometry_kc{kc}.png"),
        pdf=res("figures/retention_by_geometry_kc{kc}.pdf"),
    params:
        k_c=get_kc_si,
    log:
        "logs/figures/retention_by_geometry_kc{kc}.log",
    benchmark:
        "benchmarks/figures/retention_by_geometry_kc{kc}.tsv"
    localrule: True
    threads: 1
    resources:
        runtime=5,
        mem_mb=1000,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/figure.py"


rule figure_retention_vs_kc:
    input:
        data=res("retention.nc"),
        rc=MATPLOTLIBRC,
    output:
        png=res("figures/retention_vs_kc.png"),
        pdf=res("figures/retention_vs_kc.pdf"),
    log:
        "logs/figures/retention_vs_kc.log",
    benchmark:
        "benchmarks/figures/retention_vs_kc.tsv"
    localrule: True
    threads: 1
    resources:
        runtime=5,
        mem_mb=1000,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/figure.py"


rule figure_kinematics:
    input:
        data=res("kinematics.nc"),
        rc=MATPLOTLIBRC,
    output:
        png=res("figures/kinematics_{geometry}_kc{kc}.png"),
        pdf=res("figures/kinematics_{geometry}_kc{kc}.pdf"),
    params:
        geometry="{geometry}",
        k_c=get_kc_si,
    log:
        "logs/figures/kinematics_{geometry}_kc{kc}.log",
    benchmark:
        "benchmarks/figures/kinematics_{geometry}_kc{kc}.tsv"
    localrule: True
    threads: 1
    resources:
        runtime=5,
        mem_mb=2000,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/figure.py"


rule figure_contact_histograms:
    input:
        data=res("kinematics.nc"),
        rc=MATPLOTLIBRC,
    output:
        png=res("figures/contact_histograms_{geometry}_kc{kc}.png"),
        pdf=res("figures/contact_histograms_{geometry}_kc{kc}.pdf"),
    params:
        geometry="{geometry}",
        k_c=get_kc_si,
    log:
        "logs/figures/contact_histograms_{geometry}_kc{kc}.log",
    benchmark:
        "benchmarks/figures/contact_histograms_{geometry}_kc{kc}.tsv"
    localrule: True
    threads: 1
    resources:
        runtime=5,
        mem_mb=2000,
    conda:
        "../envs/tpmsflow.yaml"
    script:
        "../scripts/figure.py"
