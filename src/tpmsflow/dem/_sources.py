"""Numba's on-disk cache and the sibling sources that a kernel module compiles in.

Numba keys a cached kernel on its own source file only: on that file's contents from Numba 0.68 on
(numba/numba#10659), on its modification time and size before. The globals a kernel reads
from another module are frozen into its machine code: ``constants.BATCH``, ``PREFETCH_AHEAD``,
``NO_EXIT``, the dtypes. So are the functions it inlines or calls from another module:
``contact.pair_force``, ``lists._near``, and a kernel called from another module's kernel
(``forces.compute_forces`` in ``integrate.advance``) with all that it compiles in. An edit
there would leave the cached kernels running the old values and the old law. Touching the
kernel's file does not help any more, since its contents stay the same. (Found on 2026-12-20:
with ``constants.BATCH`` changed and ``integrate.py``, then the force kernel's module,
touched, the cached force kernel still had the old batch size; its scratch check refused to
run.)

So each kernel module records the digest of the sibling sources it compiles in (listed in
:data:`KERNEL_MODULES`) as ``SOURCES_DIGEST`` and passes ``cache=CACHE`` to its kernels:

- When a dependency changes, the recorded digest must change too, and with it the module's own
  file, which is what Numba keys on. ``tests/dem/test_sources.py`` fails until it has.
- A module whose recorded digest is stale compiles its kernels without the on-disk cache, with
  a warning. Such kernels are correct, only compiled on every run.

``python -m tpmsflow.kernel_sources`` prints each module's digest, and ``--write`` records them.
It goes in dependency order, since a module's recorded line is part of the sources of the
modules that compile it in.
"""

from __future__ import annotations

import hashlib
import re
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: the kernel modules and the sibling sources each compiles in, in dependency order (a
#: module's own recorded digest is part of the sources of those after it). A module whose
#: kernels call another module's kernels lists what those compile in too (``integrate.py``:
#: ``forces.compute_forces`` and the sources of ``forces.py``), so that it is found stale,
#: not cached, when one of those changed and the digests were not recorded yet; ``history.py``
#: compiles in no sibling source. ``bundles.py`` counts as compiled in: the kernels read the
#: bundles' fields by their position in the tuple, so reordering two fields of one type would
#: otherwise leave cached kernels reading the wrong array
KERNEL_MODULES = {
    "contact.py": ("constants.py",),
    "grid.py": ("constants.py",),
    "lists.py": ("constants.py", "grid.py"),
    "partition.py": ("constants.py", "lists.py"),
    "history.py": (),
    "observe.py": ("constants.py",),
    "forces.py": ("constants.py", "contact.py", "lists.py", "partition.py", "prefetch.py",
                  "bundles.py"),
    "integrate.py": ("constants.py", "contact.py", "lists.py", "partition.py", "prefetch.py",
                     "bundles.py", "forces.py"),
}

_LINE = re.compile(r'^SOURCES_DIGEST = "([0-9a-f]*)"$', re.M)


def digest(names) -> str:
    """sha256 (first 16 hex digits) of the named sibling files' contents, in that order."""
    h = hashlib.sha256()
    for name in names:
        h.update(name.encode() + b"\0" + (HERE / name).read_bytes() + b"\0")
    return h.hexdigest()[:16]


def cache_ok(module: str, recorded: str) -> bool:
    """True when ``recorded`` is the digest of the sources that the kernel module ``module``
    (its dotted name, e.g. ``tpmsflow.dem.integrate``) compiles in (:data:`KERNEL_MODULES`):
    its kernels may use Numba's on-disk cache. Otherwise a ``RuntimeWarning`` that names the
    value to record, and False."""
    names = KERNEL_MODULES[module.rsplit(".", 1)[-1] + ".py"]
    actual = digest(names)
    if actual == recorded:
        return True
    warnings.warn(f"{module}: its sources {', '.join(names)} changed since SOURCES_DIGEST was "
                  f"recorded ({recorded!r}, now {actual!r}); its kernels are compiled without "
                  "Numba's on-disk cache, so that no stale compiled code runs. Record it with "
                  "`python -m tpmsflow.kernel_sources --write`.", RuntimeWarning, stacklevel=2)
    return False


def recorded(module_file: str) -> str:
    """The ``SOURCES_DIGEST`` recorded in the kernel module ``module_file`` (a file name)."""
    m = _LINE.search((HERE / module_file).read_text())
    if m is None:
        raise ValueError(f"{module_file} records no SOURCES_DIGEST line")
    return m.group(1)


def main(argv=None) -> int:
    """``python -m tpmsflow.kernel_sources [--write]``: each module's digest and state; exit
    status 1 when one is stale and not written."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m tpmsflow.kernel_sources",
                                 description="the DEM kernel modules' SOURCES_DIGEST records")
    ap.add_argument("--write", action="store_true", help="record the current digests")
    write = ap.parse_args(argv).write
    stale = 0
    for module, names in KERNEL_MODULES.items():
        actual, now = digest(names), recorded(module)
        state = "current" if actual == now else f"stale (recorded {now})"
        if actual != now and write:
            path = HERE / module
            path.write_text(_LINE.sub(f'SOURCES_DIGEST = "{actual}"', path.read_text(), count=1))
            state = f"written (was {now})"
        elif actual != now:
            stale += 1
        print(f"{module}: SOURCES_DIGEST {actual} of {', '.join(names) or 'no sibling source'}: "
              f"{state}")
    return 1 if stale else 0
