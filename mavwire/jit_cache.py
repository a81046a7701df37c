"""Whether numba can keep a module's compiled code on disk, so that only a first start compiles;
and numba's first load without the import of scipy.linalg it would make. The simulator's
kernels and the station's use them alike (here because neither side imports the other).

numba looks for a writable cache directory in this order: ``NUMBA_CACHE_DIR`` if set, the
``__pycache__`` beside the source file, then the user's cache directory (``~/.cache/numba``
or ``$XDG_CACHE_HOME/numba``). From a read-only install the second fails and the third is
used. Where none is writable, ``@njit(cache=True)`` raises at decoration time; the modules
with compiled code then compile in memory at every start instead (slower to start, same
results), which :func:`disk_cache_available` tells them before they decorate anything.
"""

from __future__ import annotations

import importlib
import sys

import numba

BLAS_PROBE = "scipy.linalg.cython_blas"
"""What numba imports, once per process, to learn whether ``np.dot`` may call BLAS."""


def disk_cache_available(module_file: str) -> bool:
    """True if numba finds a writable cache directory for code defined in ``module_file``.

    Asks numba itself: a function whose code claims to come from ``module_file`` is decorated
    with ``cache=True`` (nothing is compiled; decorating only locates the cache)."""
    namespace: dict[str, object] = {}
    exec(compile("def _probe():\n    return 0\n", module_file, "exec"), namespace)
    try:
        probe = namespace["_probe"]
        assert callable(probe)
        numba.njit(cache=True)(probe)
    except RuntimeError:  # "cannot cache function ...: no locator available for file ..."
        return False
    return True


def load_numba_numpy() -> None:
    """Import numba's NumPy implementations, which its first load of compiled code needs,
    without the scipy.linalg import one of them makes.

    ``numba.np.arraymath`` imports scipy.linalg at its import, about 0.3 s of every
    simulator's and station's start, only to learn whether ``np.dot`` and its kin may call
    BLAS. No kernel of either calls them, so for that one import the probe's module is
    hidden (numba then takes "no BLAS", which only changes how it would compile such a
    call); scipy.linalg imports as usual
    afterwards, for the sensors' rotations and anyone else. Where numba's implementations or
    scipy.linalg are loaded already, nothing changes."""
    if "numba.np.arraymath" in sys.modules or BLAS_PROBE in sys.modules:
        return
    sys.modules[BLAS_PROBE] = None  # type: ignore[assignment]  # its import fails: "no BLAS"
    try:
        importlib.import_module("numba.np.arraymath")
    finally:
        if sys.modules.get(BLAS_PROBE, sys) is None:
            del sys.modules[BLAS_PROBE]
