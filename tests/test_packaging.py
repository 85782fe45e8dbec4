"""The package as a user installs it (issue 31): what it imports is declared, what it declares is
imported, the compiled stack is bounded to the versions tested, and a wheel (not an editable
install) carries its config schema, so that a fresh environment validates a config and dry-runs
the workflow."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
import yaml
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

#: import name -> distribution name, where they differ
DIST_OF = {"yaml": "pyyaml", "netCDF4": "netcdf4"}
#: declared distributions used without an import statement
USED_WITHOUT_IMPORT = {"netcdf4": "xarray's NetCDF engine (engine='netcdf4' in tpmsflow/io.py)"}


def _name(dist: str) -> str:
    return dist.lower().replace("_", "-")


def declared() -> dict[str, Requirement]:
    reqs = [Requirement(r) for r in PYPROJECT["project"]["dependencies"]]
    return {_name(r.name): r for r in reqs}


def imported() -> dict[str, str]:
    """Third-party top-level modules imported by the package, its workflow scripts and the
    Snakefile's Python -> the first file importing each."""
    found = {}
    files = sorted((ROOT / "src" / "tpmsflow").rglob("*.py")) + sorted((ROOT / "workflow" / "scripts").glob("*.py"))
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top in sys.stdlib_module_names or top in ("tpmsflow", "__future__"):
                    continue
                found.setdefault(_name(DIST_OF.get(top, top)), str(path.relative_to(ROOT)))
    return found


def test_every_import_is_declared():
    undeclared = {d: f for d, f in imported().items() if d not in declared() and d != "snakemake"}
    assert not undeclared, f"imported but not in pyproject's dependencies: {undeclared}"


def test_every_declaration_is_imported():
    used = set(imported()) | {"snakemake"}  # the Snakefile's own
    unused = sorted(set(declared()) - used - set(USED_WITHOUT_IMPORT))
    assert not unused, f"declared in pyproject but never imported: {unused}"
    assert 'engine="netcdf4"' in (ROOT / "src" / "tpmsflow" / "io.py").read_text()


@pytest.mark.parametrize("dist", ["numba", "llvmlite", "numpy", "snakemake"])
def test_compiled_stack_bounded_and_installed_version_inside(dist):
    req = declared()[dist]
    assert any(s.operator in ("<", "<=", "~=", "==") for s in req.specifier), f"{req}: no upper bound"
    assert req.specifier.contains(metadata.version(dist), prereleases=True), (
        f"installed {dist} {metadata.version(dist)} is outside the declared {req}")


def test_conda_env_lists_the_same_packages():
    env = yaml.safe_load((ROOT / "workflow" / "envs" / "tpmsflow.yaml").read_text())
    conda = {d.split()[0]: d for d in env["dependencies"] if isinstance(d, str)}
    conda_of = {"matplotlib": "matplotlib-base"}
    for name, req in declared().items():
        if name == "snakemake":
            continue  # the running Snakemake's, not the job environment's
        entry = conda.get(conda_of.get(name, name))
        assert entry is not None, f"{name} missing from workflow/envs/tpmsflow.yaml"
        spec = SpecifierSet(entry.split(None, 1)[1] if " " in entry else "")
        assert spec == req.specifier, f"workflow/envs/tpmsflow.yaml {entry!r} differs from pyproject's {req}"
    assert "tqdm" not in conda


def _run(cmd, **kw):
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def test_wheel_install_validates_and_dry_runs(tmp_path):
    """`pip install .` (a wheel, no source tree behind it) in a fresh virtual environment: the
    schema is found inside the installed package, a config validates, and the workflow of a plain
    copy of the repository (no src/) dry-runs. The venv sees this interpreter's site-packages for
    the dependencies (nothing is downloaded); tpmsflow itself comes from the wheel."""
    wheels = tmp_path / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels), str(ROOT)])
    wheel = next(wheels.glob("tpmsflow-*.whl"))
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)])
    py = venv / "bin" / "python"
    # --force-reinstall: a tpmsflow of the outer environment (an editable install) would count as
    # already there; pip leaves that one alone ("outside environment") and installs the wheel here
    _run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "--force-reinstall", "-q", str(wheel)])
    # a user's checkout of the workflow, without the package sources
    work = tmp_path / "workflow copy"
    work.mkdir()
    for item in ("Snakefile", "workflow", "config", ".test"):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copy)(src, work / item)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    code = ("import tpmsflow, tpmsflow.config as c; print(tpmsflow.__file__); "
            "print(c.load('config/config.yaml')['geometries'])")
    out = _run([str(py), "-c", code], cwd=work, env=env).stdout
    assert str(venv) in out.splitlines()[0], f"tpmsflow imported from outside the venv: {out}"
    dry = _run([str(py), "-m", "snakemake", "-n", "--cores", "2", "--configfile", ".test/config.yaml",
                "--directory", str(tmp_path / "wd")], cwd=work, env=env)
    assert "discharge" in dry.stdout + dry.stderr
