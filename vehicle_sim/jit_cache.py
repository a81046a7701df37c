"""Whether numba can keep a module's compiled code on disk, so that only a first start compiles.

numba looks for a writable cache directory in this order: ``NUMBA_CACHE_DIR`` if set, the
``__pycache__`` beside the source file, then the user's cache directory (``~/.cache/numba``
or ``$XDG_CACHE_HOME/numba``). From a read-only install the second fails and the third is
used. Where none is writable, ``@njit(cache=True)`` raises at decoration time; the modules
with compiled code then compile in memory at every start instead (slower to start, same
results), which :func:`disk_cache_available` tells them before they decorate anything.
"""

from __future__ import annotations

import numba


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
