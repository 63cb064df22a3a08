"""The compiled plant step, where it was built: one call per control period.

:class:`~ftc_pin.plant.engine.PinocchioEngine`'s fused path integrates the plant
with four ABA calls and four kernel calls per RK4 step, each from Python. The
extension ``ftc_pin.plant._native`` (``_native.cpp``, built at install by
``CMakeLists.txt`` against the pin wheel's own Pinocchio, Boost.Python and
eigenpy) does the same period in one call: the same operations in the same
order, and the same ABA (the explicit instantiation in the wheel's
``libpinocchio_default`` that ``pinocchio.aba`` runs, not a copy compiled here), so
the two paths give the same bytes
(``tests/test_native.py``).

It is used when it was built, from the ``_native.cpp`` that is installed, against
the Pinocchio that is running, and ``FTC_PIN_NATIVE`` is not ``0`` in the
environment; the engine then uses it for float64 states (the Python path takes
any). Otherwise the plain-Python path runs, and :data:`STATUS` says why.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import pinocchio as pin

__all__ = ["AVAILABLE", "SOURCE_SHA256", "STATUS", "FusedStep"]


def _load(source: Path | None = None) -> tuple[Any, str]:
    """The extension and a status line; ``source``: the C++ file it must be built from."""
    if os.environ.get("FTC_PIN_NATIVE", "") == "0":
        return None, "off: FTC_PIN_NATIVE=0 in the environment"
    try:
        from . import _native  # type: ignore[attr-defined]
    except ImportError as exc:
        return None, f"not built or not loadable ({exc}); reinstall ftc_pin to build it"
    except Exception as exc:  # a module init that failed (another eigenpy, Boost)
        return None, f"not loadable ({type(exc).__name__}: {exc}); reinstall ftc_pin"
    built = getattr(_native, "PINOCCHIO_VERSION", "?")
    if built != pin.__version__:
        return None, (
            f"built against pin {built}, but pin {pin.__version__} is running; "
            "reinstall ftc_pin to rebuild it"
        )
    source = source or Path(__file__).with_name("_native.cpp")
    try:
        shipped = hashlib.sha256(source.read_bytes()).hexdigest()
    except OSError:
        shipped = None
    if shipped is not None and shipped != getattr(_native, "SOURCE_SHA256", ""):
        # an editable install whose C++ file was edited after the build: the extension
        # would not be the code that the results' digest names
        return None, (
            f"built from another {source.name} than the one installed; reinstall ftc_pin "
            "to rebuild it"
        )
    return _native, f"on: built against pin {built}"


_ext, STATUS = _load()
#: whether the compiled step is used
AVAILABLE: bool = _ext is not None
#: the SHA-256 of the C++ source the extension was built from ("" when not used)
SOURCE_SHA256: str = _ext.SOURCE_SHA256 if _ext is not None else ""
#: ``FusedStep(nv, substeps, rk4, amp, sig, has_sig, damping, coulomb, friction)``, whose
#: ``advance(model, data, q, v, tau, dt, q_out, v_out)`` integrates one period; None when
#: not available
FusedStep = _ext.FusedStep if _ext is not None else None
