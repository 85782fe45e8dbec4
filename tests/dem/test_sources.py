"""The kernel modules record the digest of the sibling sources they compile in
(:mod:`tpmsflow.dem._sources`): Numba keys its on-disk cache on a kernel's own file alone, so
without that record an edit of ``constants.py`` or ``contact.py`` would leave stale compiled
kernels running (found on 2026-12-20 with Numba 0.68, which keys on file contents: touching
``integrate.py`` no longer invalidated its cache)."""

import ast
import importlib
import warnings
from pathlib import Path

import pytest

from tpmsflow.dem import _sources

pytestmark = pytest.mark.nojit_ok

DEM = Path(_sources.__file__).resolve().parent


def _siblings_and_cached(path):
    """(sibling modules ``path`` imports, whether it defines a kernel with ``cache=...``)."""
    tree = ast.parse(path.read_text())
    siblings = {f"{node.module}.py" for node in ast.walk(tree)
                if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module}
    cached = any(isinstance(node, ast.keyword) and node.arg == "cache" for node in ast.walk(tree))
    return siblings - {"_sources.py"}, cached


def test_every_recorded_digest_is_current():
    stale = {m: (_sources.recorded(m), _sources.digest(names))
             for m, names in _sources.KERNEL_MODULES.items()
             if _sources.recorded(m) != _sources.digest(names)}
    assert not stale, (f"stale SOURCES_DIGEST (recorded, now): {stale}; run "
                       "`python -m tpmsflow.kernel_sources --write`")


def test_every_cached_kernel_module_lists_what_it_compiles_in():
    """A module with cached kernels that imports a sibling must be in KERNEL_MODULES, list
    every sibling it imports, come after the kernel modules among them (their recorded line is
    part of its sources), and pass its CACHE flag to every kernel."""
    order = list(_sources.KERNEL_MODULES)
    for path in sorted(DEM.glob("*.py")):
        siblings, cached = _siblings_and_cached(path)
        if not (cached and siblings):
            continue
        name = path.name
        assert name in _sources.KERNEL_MODULES, f"{name}: cached kernels, not in KERNEL_MODULES"
        listed = set(_sources.KERNEL_MODULES[name])
        assert siblings <= listed, f"{name} imports {sorted(siblings - listed)}, not listed"
        for dep in listed & set(order):
            assert order.index(dep) < order.index(name), f"{dep} must come before {name}"
        module = importlib.import_module(f"tpmsflow.dem.{path.stem}")
        assert module.CACHE is True, name
        assert "cache=True" not in path.read_text(), f"{name}: a kernel bypasses CACHE"


def test_a_stale_digest_turns_the_cache_off_with_a_warning():
    name = "tpmsflow.dem.integrate"
    now = _sources.digest(_sources.KERNEL_MODULES["integrate.py"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _sources.cache_ok(name, now) is True
    with pytest.warns(RuntimeWarning, match=rf"{name}: its sources constants.py, contact.py, "
                      r"lists.py, partition.py, prefetch.py, bundles.py, forces.py changed"
                      r".*kernel_sources --write"):
        assert _sources.cache_ok(name, "0" * 16) is False


def test_the_digest_follows_every_source_byte(tmp_path, monkeypatch):
    for name in ("a.py", "b.py"):
        (tmp_path / name).write_text("BATCH = 128\n")
    monkeypatch.setattr(_sources, "HERE", tmp_path)
    before = _sources.digest(("a.py", "b.py"))
    assert before == _sources.digest(("a.py", "b.py"))
    (tmp_path / "b.py").write_text("BATCH = 129\n")
    assert _sources.digest(("a.py", "b.py")) != before
    assert _sources.digest(("b.py", "a.py")) != _sources.digest(("a.py", "b.py"))


def test_write_records_in_dependency_order(tmp_path, monkeypatch):
    """``--write`` on a copy of the package's kernel sources with constants.py edited: every
    module's record becomes current in one pass (integrate.py's digest covers the modules
    written before it)."""
    for name in set(_sources.KERNEL_MODULES) | {n for v in _sources.KERNEL_MODULES.values()
                                                for n in v}:
        (tmp_path / name).write_text((DEM / name).read_text())
    (tmp_path / "constants.py").write_text((DEM / "constants.py").read_text() + "\n# edited\n")
    monkeypatch.setattr(_sources, "HERE", tmp_path)
    assert _sources.main([]) == 1  # stale, not written
    assert _sources.main(["--write"]) == 0
    assert _sources.main([]) == 0
    for m, names in _sources.KERNEL_MODULES.items():
        assert _sources.recorded(m) == _sources.digest(names), m
    # integrate.py's own file changed (what Numba's cache is keyed on), though only
    # constants.py was edited
    assert (tmp_path / "integrate.py").read_text() != (DEM / "integrate.py").read_text()
