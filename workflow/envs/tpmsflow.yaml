# Software of every rule (used with `snakemake --sdm conda`); the default is the active Python
# environment with `pip install -e .` done, which provides the same packages.
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python >=3.11
  - numpy >=1.26,<2.5
  - numba >=0.59,<0.69
  - llvmlite >=0.42,<0.51
  - scipy >=1.11,<1.18
  - xarray >=2023.12,<2027
  - netcdf4 >=1.6.5,<1.8
  - matplotlib-base >=3.8,<3.12
  - pyyaml >=6.0,<7
  - jsonschema >=4.20,<5
  - pip
  - pip:
      - -e ../..
