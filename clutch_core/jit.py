"""Optional compiled kernels: one plain-Python source, run as is or compiled by numba.

A kernel is a plain-Python function of floats, tuples/lists and flat arrays (no objects),
marked with :func:`jitable`.  The pure path calls it unchanged (the reference form); the
compiled path hands the *same function objects* to numba (``register_jitable`` for the
helpers, ``njit(cache=True)`` for the entry points), so there is no second copy of a
formula that could drift.  numba is imported only when a compiled kernel is asked for
(``kernel: numba`` or ``auto``), so the pure path neither needs it installed nor pays its
import time.

Kernel choices (``sim.kernel`` in ``config/plant.yaml``, ``rom.kernel`` in
``config/thermal.yaml``):

* ``python`` - the plain-Python reference;
* ``numba``  - compiled; an error when numba cannot be imported;
* ``auto``   - compiled when numba imports, else the reference (silently).

``cache=True``: the machine code is cached beside the source (``__pycache__``), so only the
first process after a change of the source pays the compile; later ones load it.  numba
checks only the entry point's own file for changes, so an entry point and every kernel it
calls live in one file (``clutch_plant/kernels.py``; ``clutch_thermal/rom.py``).
"""

from __future__ import annotations

__all__ = ["KERNEL_CHOICES", "jitable", "numba_module", "compiled", "resolve"]

#: the admissible values of a kernel selection key
KERNEL_CHOICES = ("auto", "python", "numba")

_HELPERS: list = []          # functions marked jitable, in definition order
_REGISTERED: set = set()     # ids of the helpers handed to numba.register_jitable
_COMPILED: dict = {}         # id(entry function) -> numba dispatcher
_NUMBA: list = []            # [module or None] once tried


def jitable(fn):
    """Mark ``fn`` as a kernel function; returned unchanged (the pure path calls it as is)."""
    _HELPERS.append(fn)
    return fn


def numba_module():
    """The numba module, or None when it cannot be imported (tried once per process)."""
    if not _NUMBA:
        try:
            import numba  # noqa: PLC0415  (optional dependency: imported only when asked for)
        except Exception:          # ImportError, or a broken llvmlite
            numba = None
        _NUMBA.append(numba)
    return _NUMBA[0]


def resolve(choice: str, what: str = "kernel") -> str:
    """``"python"`` or ``"numba"`` for the selection ``choice`` (:data:`KERNEL_CHOICES`).

    ValueError for an unknown choice, or ``"numba"`` asked for and numba not importable.
    """
    if choice not in KERNEL_CHOICES:
        raise ValueError(f"{what}: {choice!r} not in {KERNEL_CHOICES}")
    if choice == "python":
        return "python"
    if numba_module() is None:
        if choice == "numba":
            raise ValueError(f"{what}: 'numba' asked for but numba cannot be imported (use 'auto' or 'python')")
        return "python"
    return "numba"


def compiled(fn):
    """The numba dispatcher of the entry point ``fn`` (compiled or loaded from the cache on first call).

    Every :func:`jitable` helper is registered with numba first, so ``fn`` may call them.
    """
    d = _COMPILED.get(id(fn))
    if d is not None:
        return d
    numba = numba_module()
    if numba is None:
        raise ValueError("numba cannot be imported")
    from numba.extending import register_jitable  # noqa: PLC0415
    for h in _HELPERS:
        if id(h) not in _REGISTERED and h is not fn:
            register_jitable(h)
            _REGISTERED.add(id(h))
    d = numba.njit(cache=True)(fn)
    _COMPILED[id(fn)] = d
    return d
