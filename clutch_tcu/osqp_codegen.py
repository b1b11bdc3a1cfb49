"""OSQP embedded code generation for one QP of the mMPC bank, compiled on first use.

``osqp.OSQP.codegen(folder, parameters='matrices', extension_name=None)`` (osqp 1.x) writes
the C solver of one set-up problem: OSQP's embedded sources plus a workspace file that
holds the problem data, the settings, the scaling and the factorised KKT matrix as static
data (embedded mode 2: ``q``, ``l``, ``u`` and the values of ``P``/``A`` can be updated,
the sparsity pattern is fixed).  :func:`build` compiles that with
``clutch_tcu/osqp_codegen_shim.c`` (four exported C functions, one call per control step)
into a shared object loaded with :mod:`ctypes`; :class:`CodegenSolver` drives it.

Why ctypes, not the generated pybind11 wrapper: that wrapper's CMake project fetches
pybind11 from GitHub at build time (no network on an offline machine or CI runner), needs
a C++ compiler and a CMake configure per member; the shim is plain C, one compiler call.

When it is built, and where (the decision, issue #15):

* On first use, into a cache directory keyed by a hash of everything the generated code
  embeds: the sparsity patterns *and values* of ``P`` and ``A`` and the vectors of the
  set-up (OSQP's Ruiz scaling and the first factorisation are computed from them), the
  settings, the osqp version, the shim source and the compiler command.  These come from
  ``config/tcu.yaml`` and the plant parameters *at run time* (a scenario, a sweep row or a
  ROS parameter file may change the horizon or a weight), so an install-time build could
  only cover the shipped defaults and would silently go stale; a keyed cache cannot (and
  ``pip install`` builds in an isolated environment without osqp and numpy).  OSQP's
  library sources are compiled once per osqp version, compiler and CPU (:func:`_library`),
  a member then compiles only its workspace file and the shim (about a second); later
  processes reuse the cache.
* Cache directory: ``$CLUTCH_TCU_CODEGEN_CACHE``, else ``$XDG_CACHE_HOME/clutch_tcu/osqp_codegen``,
  else ``~/.cache/clutch_tcu/osqp_codegen``.  Concurrent processes (pytest-xdist, the ROS
  nodes) serialise on a per-key lock file and publish a build with an atomic rename.
* No C compiler, or a failed build: :class:`CodegenUnavailable`; the caller
  (:func:`clutch_tcu.osqp_adapter.make_solver`) falls back to the Python OSQP path and
  logs one line saying why.

One solver instance per shared-object *copy*: the generated solver is a static C object,
so :class:`CodegenSolver` loads a private copy of the cached file (copied, ``dlopen``-ed,
unlinked) -- two controllers in one process never share a workspace.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import json
import os
import platform
import shlex
import shutil
import subprocess
import sysconfig
import tempfile
from pathlib import Path

import numpy as np
import osqp

__all__ = ["CodegenUnavailable", "CodegenSolver", "build", "compiler", "cache_root",
           "structure_key"]

SHIM = Path(__file__).with_name("osqp_codegen_shim.c")
PREFIX = "ws_"                       # generated names: ws_solver, ws_workspace.{c,h}
CFLAGS = ("-O3", "-DNDEBUG", "-fPIC", "-shared", "-fvisibility=hidden", "-std=c99")
#: tried first: the build machine's instruction set (FMA, AVX: ~30 % less time per solve,
#: bench/bench_mpc.py); the cache key then carries the CPU's identity (``_cpu_id``)
NATIVE = ("-march=native",)
SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


class CodegenUnavailable(RuntimeError):
    """No generated solver: no C compiler, or code generation / compilation failed."""


def compiler() -> str | None:
    """The C compiler executable (first word of ``$CC``, else of Python's configured ``CC``,
    else ``cc``/``gcc``), or ``None`` when none is on ``PATH``."""
    for cand in (os.environ.get("CC"), sysconfig.get_config_var("CC"), "cc", "gcc"):
        words = shlex.split(cand) if cand else []
        exe = shutil.which(words[0]) if words else None
        if exe:
            return exe
    return None


def cache_root() -> Path:
    env = os.environ.get("CLUTCH_TCU_CODEGEN_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "clutch_tcu" / "osqp_codegen"


def _settings_items(settings: dict) -> list:
    return sorted((k, repr(v)) for k, v in settings.items())


def structure_key(P, q, A, l, u, settings: dict, cc: str) -> str:
    """SHA-256 (hex, 24 chars) of what the generated code embeds (see the module docstring)."""
    h = hashlib.sha256()
    for M in (P, A):
        h.update(np.asarray(M.shape, np.int64).tobytes())
        for a in (M.indptr, M.indices):
            h.update(np.ascontiguousarray(a, np.int64).tobytes())
        h.update(np.ascontiguousarray(M.data, np.float64).tobytes())
    for v in (q, l, u):
        h.update(np.ascontiguousarray(v, np.float64).tobytes())
    h.update(json.dumps([_settings_items(settings), osqp.__version__, list(CFLAGS + NATIVE), cc,
                         _cpu_id()]).encode())
    h.update(SHIM.read_bytes())
    return h.hexdigest()[:24]


def _cpu_id() -> str:
    """Model name and feature flags of this CPU (Linux ``/proc/cpuinfo``), else the machine
    type: a cache shared between machines never hands one a ``-march=native`` build of
    another."""
    try:
        with open("/proc/cpuinfo") as f:
            lines = [ln for ln in f.read(65536).splitlines()
                     if ln.startswith(("model name", "flags", "Features", "CPU part"))]
        return "\n".join(sorted(set(lines)))
    except OSError:
        return platform.machine()


def build(P, q, A, l, u, settings: dict) -> Path:
    """Path of the compiled solver of this problem (generated and compiled if not cached).

    ``P`` upper-triangular CSC, ``A`` CSC (sorted indices), ``settings``: keyword arguments
    of ``osqp.OSQP.setup``.  Raises :class:`CodegenUnavailable`."""
    cc = compiler()
    if cc is None:
        raise CodegenUnavailable("no C compiler on PATH (set CC)")
    key = structure_key(P, q, A, l, u, settings, cc)
    root = cache_root()
    final = root / key
    lib = final / "solver.so"
    if lib.is_file():
        return lib
    try:
        root.mkdir(parents=True, exist_ok=True)
        with open(root / f"{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)          # another process may be building it
            if lib.is_file():
                return lib
            tmp = Path(tempfile.mkdtemp(prefix=f"{key}.", dir=root))
            try:
                _generate_and_compile(P, q, A, l, u, settings, cc, tmp)
                (tmp / "key.json").write_text(json.dumps(
                    {"osqp": osqp.__version__, "n": int(P.shape[0]), "m": int(A.shape[0]),
                     "nnz_P": int(P.nnz), "nnz_A": int(A.nnz), "settings": _settings_items(settings),
                     "compiler": cc}, indent=1))
                os.rename(tmp, final)                 # atomic publish
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
    except OSError as exc:
        raise CodegenUnavailable(f"cache {root}: {exc}") from None
    return lib


def _generate_and_compile(P, q, A, l, u, settings, cc, out: Path) -> None:
    solver = osqp.OSQP()
    solver.setup(P, q, A, l, u, **settings)
    src = out / "src"
    try:
        solver.codegen(str(src), parameters="matrices", extension_name=None, prefix=PREFIX,
                       force_rewrite=True)
    except (AssertionError, OSError) as exc:
        raise CodegenUnavailable(f"osqp {osqp.__version__} codegen failed: {exc}") from None
    objects, flags = _library(cc, src, out.parent)
    inc = [f"-I{src / 'inc' / 'public'}", f"-I{src / 'inc' / 'private'}", f"-I{src}"]
    cmd = [cc, *flags, *inc, f'-DCG_WORKSPACE_H="{PREFIX}workspace.h"', f"-DCG_SOLVER={PREFIX}solver",
           str(src / f"{PREFIX}workspace.c"), str(SHIM), *objects, "-o", str(out / "solver.so"), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    (out / "build.log").write_text(" ".join(shlex.quote(c) for c in cmd) + "\n" + r.stdout + r.stderr)
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["?"])[-1]
        raise CodegenUnavailable(f"{cc} failed ({r.returncode}): {tail}")
    shutil.rmtree(src, ignore_errors=True)           # the shared object is all that is kept


def _library(cc: str, src: Path, root: Path):
    """Object files of OSQP's embedded library sources, compiled once per osqp version,
    configuration header, compiler and CPU (they do not depend on the problem: only the
    workspace file does), so a member's build compiles two small files.
    Returns ``(object paths, flags used)``."""
    files = sorted((src / "src").glob("*.c")) + sorted((src / "inc").rglob("*.h")) + [src / "osqp_configure.h"]
    h = hashlib.sha256()
    for f in files:       # (the generated header's time stamp aside)
        text = b"\n".join(ln for ln in f.read_bytes().splitlines() if b"autogenerated by OSQP on" not in ln)
        h.update(f.relative_to(src).as_posix().encode() + b"\0" + text)
    h.update(json.dumps([list(CFLAGS + NATIVE), cc, _cpu_id()]).encode())
    key = "lib-" + h.hexdigest()[:24]
    final = root / key
    if not (final / "flags.json").is_file():
        with open(root / f"{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (final / "flags.json").is_file():
                tmp = Path(tempfile.mkdtemp(prefix=f"{key}.", dir=root))
                try:
                    sources = [str(p) for p in sorted((src / "src").glob("*.c"))]
                    inc = [f"-I{src / 'inc' / 'public'}", f"-I{src / 'inc' / 'private'}", f"-I{src}"]
                    log = []
                    for flags in (CFLAGS + NATIVE, CFLAGS):   # a compiler without -march=native: portable
                        cmd = [cc, *flags, "-c", *inc, *sources]
                        r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
                        log.append(" ".join(shlex.quote(c) for c in cmd) + "\n" + r.stdout + r.stderr)
                        if r.returncode == 0:
                            break
                    (tmp / "build.log").write_text("\n".join(log))
                    if r.returncode != 0:
                        tail = (r.stderr.strip().splitlines() or ["?"])[-1]
                        raise CodegenUnavailable(f"{cc} failed ({r.returncode}): {tail}")
                    (tmp / "flags.json").write_text(json.dumps(list(flags)))
                    os.rename(tmp, final)
                finally:
                    shutil.rmtree(tmp, ignore_errors=True)
    flags = tuple(json.loads((final / "flags.json").read_text()))
    return sorted(str(p) for p in final.glob("*.o")), flags


class CodegenSolver:
    """One instance of the generated solver of :func:`build` (``lib``: its path).

    The same calls as :class:`clutch_tcu.osqp_adapter.PythonOsqp`:
    :meth:`update_constraint_matrix`, :meth:`solve_step`.  ``q``, ``l``, ``u`` and the warm
    start are read from the caller's arrays through pointers taken once
    (:meth:`bind`): the arrays must stay the same objects (C-contiguous float64)."""

    kind = "codegen"

    def __init__(self, lib: Path):
        root = Path(lib).parent.parent
        fd, path = tempfile.mkstemp(prefix="instance.", suffix=".so", dir=root)
        try:
            with os.fdopen(fd, "wb") as f, open(lib, "rb") as g:
                shutil.copyfileobj(g, f)
            self._lib = ctypes.CDLL(path)             # private copy: its own static workspace
        except OSError as exc:
            raise CodegenUnavailable(f"{lib}: cannot load ({exc})") from None
        finally:
            try:
                os.unlink(path)
            except OSError:
                pass
        L = self._lib
        L.cg_float_size.restype = L.cg_int_size.restype = ctypes.c_int    # (OSQPInt: int or long long)
        isz = L.cg_int_size()
        c_int = {4: ctypes.c_int32, 8: ctypes.c_int64}.get(isz)
        if L.cg_float_size() != 8 or c_int is None:
            raise CodegenUnavailable(f"{lib}: OSQPFloat is not a double or OSQPInt has {isz} bytes")
        L.cg_float_size.restype = L.cg_int_size.restype = c_int
        vp = ctypes.c_void_p
        L.cg_init.argtypes = [vp, vp]
        L.cg_init.restype = c_int
        L.cg_solve.argtypes = [vp] * 8
        L.cg_solve.restype = c_int
        L.cg_update_A.argtypes = [vp, c_int]
        L.cg_update_A.restype = c_int
        L.cg_status.restype = ctypes.c_char_p
        n, m = c_int(), c_int()
        if L.cg_init(ctypes.byref(n), ctypes.byref(m)) != 0:
            raise CodegenUnavailable(f"{lib}: cg_init failed")
        self.n, self.m = n.value, m.value
        self._x = np.empty(self.n)                    # solution buffers (copied out)
        self._y = np.empty(self.m)
        self._iters = c_int()
        self._status_text: dict[int, str] = {}
        self._solve = L.cg_solve
        self._args = None
        L.cg_bind_fill.argtypes = [vp, vp]
        L.cg_bind_fill.restype = c_int
        L.cg_fill.argtypes = []
        L.cg_fill.restype = c_int
        L.cg_step.argtypes = [c_int, c_int, vp]
        L.cg_step.restype = c_int
        self._c_int = c_int
        L.cg_discretise.argtypes = [vp, vp, c_int, c_int, ctypes.c_double, vp, vp, vp, vp]
        L.cg_discretise.restype = c_int
        self._fill_bound = None

    def bind(self, q, l, u, x_warm, y_warm) -> None:
        """Fix the arrays :meth:`solve_step` reads (pointers taken here, once)."""
        for a, size in ((q, self.n), (l, self.m), (u, self.m), (x_warm, self.n), (y_warm, self.m)):
            if not (a.dtype == np.float64 and a.flags.c_contiguous and a.size == size):
                raise ValueError("bind: float64 C-contiguous arrays of sizes n, m, m, n, m")
        self._bound = (q, l, u, x_warm, y_warm)       # keep them alive
        self._args = tuple(a.ctypes.data for a in (q, l, u, x_warm, y_warm, self._x, self._y)) + (
            ctypes.addressof(self._iters),)

    #: order of the arrays of :meth:`bind_fill` (the shim's ``F_*`` enum, after the bound
    #: q, l, u, x_warm, y_warm, x, y)
    FILL_INPUTS = ("x0", "x_ref", "u_ref", "u_prev", "u_lo", "u_hi", "du_lo", "du_hi",
                   "soft_lo", "soft_hi", "idx", "idu", "ids", "mQsT", "mPNs", "mRsT", "Ss")

    def bind_fill(self, arrays: dict, up, dims) -> None:
        """Bind the inputs of the C vector assembly (``cg_fill``: the numpy
        :meth:`clutch_tcu.qp.LinearMpc._fill`, operation by operation) once: ``arrays``
        maps :attr:`FILL_INPUTS` to float64 C-contiguous arrays of their final shapes
        (read at every :meth:`fill_step`), ``up`` (nu,) receives the clipped scaled
        previous input; ``dims`` = ``(nx, nu, N, ns, row_box, row_rate, row_soft_lo,
        row_soft_hi, iu)``.  After :meth:`bind`."""
        if self._args is None:
            raise RuntimeError("bind_fill: bind() first")
        arrs = [arrays[k] for k in self.FILL_INPUTS] + [up]
        for a in arrs:
            if not (a.dtype == np.float64 and a.flags.c_contiguous):
                raise ValueError("bind_fill: float64 C-contiguous arrays")
        q, l, u, xw, yw = self._bound
        arrs += [q, l, u, xw, yw, self._x, self._y]
        ptrs = (ctypes.c_void_p * len(arrs))(*[a.ctypes.data for a in arrs])
        d = (self._c_int * len(dims))(*[int(v) for v in dims])
        if self._lib.cg_bind_fill(ptrs, d) != 0:
            raise ValueError("bind_fill: nu > 8 or nx > 16 not supported by the shim")
        self._fill_bound = (arrs, ptrs, d)            # keep them alive
        self._iters_ref = ctypes.byref(self._iters)

    def fill(self) -> None:
        """Write ``q``, ``l``, ``u`` and ``up`` from the bound inputs (C, no solve)."""
        if self._fill_bound is None or self._lib.cg_fill() != 0:
            raise RuntimeError("fill: bind_fill() first")

    def _result(self, st: int):
        """``(status_val, status, iterations, x, y)`` of the solve that returned ``st``."""
        if st < 0:
            raise RuntimeError(f"generated OSQP solver: error {-st}")
        text = self._status_text.get(st)
        if text is None:
            text = self._status_text[st] = self._lib.cg_status().decode()
        return st, text, self._iters.value, self._x.copy(), self._y.copy()

    def fill_step(self, fill: bool = True):
        """:meth:`fill` (if ``fill``), then :meth:`solve_step`, in one C call."""
        st = self._lib.cg_step(1 if fill else 0, 1, self._iters_ref)
        return self._result(st)

    def discretise(self, Ac, Bc, dt_s: float, scale):
        """:func:`clutch_tcu.linearize.discretise` ``(Ac, Bc, dt_s, x_scale, u_scale)`` in C:
        ``(A, B, G)``; ``scale`` = ``[x_scale, u_scale, x_scale]`` (float64, contiguous)."""
        Ac = np.ascontiguousarray(Ac, np.float64)
        Bc = np.ascontiguousarray(Bc, np.float64)
        n, m = Bc.shape
        A, B, G = np.empty((n, n)), np.empty((n, m)), np.empty((n, n))
        err = self._lib.cg_discretise(Ac.ctypes.data, Bc.ctypes.data, n, m, dt_s, scale.ctypes.data,
                                      A.ctypes.data, B.ctypes.data, G.ctypes.data)
        if err:
            raise RuntimeError(f"cg_discretise: error {err}")
        return A, B, G

    def update_constraint_matrix(self, Ax) -> None:
        """New values of ``A`` (same pattern, CSC order): OSQP refactors its KKT matrix."""
        Ax = np.ascontiguousarray(Ax, np.float64)
        err = self._lib.cg_update_A(Ax.ctypes.data, Ax.size)
        if err:
            raise RuntimeError(f"osqp_update_data_mat: error {err}")

    def solve_step(self):
        """Update ``q``, ``l``, ``u`` from the bound arrays, warm start from the bound
        ``x_warm``/``y_warm``, solve: ``(status_val, status, iterations, x, y)`` with fresh
        ``x`` (n,) and ``y`` (m,)."""
        st = self._solve(*self._args)
        return self._result(st)
