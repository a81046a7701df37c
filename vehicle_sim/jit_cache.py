"""Whether numba can keep a module's compiled code on disk, so that only a first start compiles.

numba looks for a writable cache directory in this order: ``NUMBA_CACHE_DIR`` if set, the
``__pycache__`` beside the source file, then the user's cache directory (``~/.cache/numba``
or ``$XDG_CACHE_HOME/numba``). From a read-only install the second fails and the third is
used. Where none is writable, ``@njit(cache=True)`` raises at decoration time; the modules
with compiled code then compile in memory at every start instead (slower to start, same
results), which :func:`disk_cache_available` tells them before they decorate anything.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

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


@contextlib.contextmanager
def without_blas_probe() -> Iterator[None]:
    """numba's first load of compiled code, without importing scipy.linalg for it.

    That first load imports numba's NumPy implementations, and one of them
    (``numba.np.arraymath``) imports scipy.linalg, about 0.3 s of every simulator start, only
    to learn whether ``np.dot`` and its kin may call BLAS. No kernel here calls them, so for
    the block the probe's module is hidden (numba then takes "no BLAS", which only changes how
    it would compile such a call); scipy.linalg imports as usual after it. In a process where
    numba's implementations or scipy.linalg are loaded already, the block changes nothing."""
    if "numba.np.arraymath" in sys.modules or BLAS_PROBE in sys.modules:
        yield
        return
    sys.modules[BLAS_PROBE] = None  # type: ignore[assignment]  # import fails: "no BLAS"
    try:
        yield
    finally:
        if sys.modules.get(BLAS_PROBE, sys) is None:
            del sys.modules[BLAS_PROBE]
