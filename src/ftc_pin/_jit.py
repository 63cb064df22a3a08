"""Optional compilation: numba's ``njit`` when numba is installed, else the plain function.

The numerical kernels of ftc_pin (the DSMC law, the RK4 stages) are written
once, as scalar loops in plain Python. With numba (``pip install
'ftc_pin[fast]'``) they are compiled; without it the same source runs as
Python. There is no second implementation: both paths execute the same
operations in the same order on IEEE doubles (numba does not contract or
reassociate floating point without ``fastmath``), and the tests check that
they agree bit for bit.

:data:`BACKEND` says which path runs: ``"numba"`` or ``"python"`` (numba
missing, or ``NUMBA_DISABLE_JIT=1``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

__all__ = ["BACKEND", "HAVE_NUMBA", "Backend", "jit", "python_function"]

Backend = Literal["numba", "python"]

try:  # pragma: no cover - depends on the environment
    import numba
    from numba.core import config as _numba_config

    HAVE_NUMBA = not bool(_numba_config.DISABLE_JIT)
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

#: the path the kernels take in this process
BACKEND: Backend = "numba" if HAVE_NUMBA else "python"


def jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Compile ``fn`` with ``numba.njit(cache=True)`` where numba is usable; else return it."""
    if not HAVE_NUMBA:
        return fn
    return numba.njit(cache=True)(fn)


def python_function(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The plain-Python source of a kernel made by :func:`jit` (itself when not compiled)."""
    return getattr(fn, "py_func", fn)
