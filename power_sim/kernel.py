"""Which implementation evaluates the DAE residual f(z): compiled C or numpy.

:meth:`power_sim.model.DaeModel.rhs_fast` has two implementations of the same arithmetic:

* ``"c"``: the extension ``power_sim._rhs_kernel`` (``power_sim/_rhs_kernel.c``, built by
  ``make setup`` / ``pip install``), which runs the feature formation of the numpy path in
  C and applies the same linear maps as sparse matrices. It exists because at a batch of
  one the numpy path's per-call overhead, not its arithmetic, is the cost of a scenario.
* ``"numpy"``: the reference, used when the extension is not built (no C compiler) or when
  the environment variable ``POWER_SIM_KERNEL=numpy`` asks for it.

Both agree to round-off (sums are taken in another order; libm's sin may differ from
numpy's in the last bit), which ``tests/power_sim/test_kernel.py`` checks. Within one
backend a scenario gives the same bits alone or in a batch. :data:`BACKEND` names the one
in use; the benchmark and ``gridtune doctor`` print it.
"""

from __future__ import annotations

import os

import numpy as np

_REQUESTED = os.environ.get("POWER_SIM_KERNEL", "").strip().lower()
if _REQUESTED not in ("", "c", "numpy"):
    raise ImportError(f"POWER_SIM_KERNEL={_REQUESTED!r}: expected 'c' or 'numpy'")

_ext = None
IMPORT_ERROR: str | None = None  # why the compiled kernel did not import, if it did not
if _REQUESTED != "numpy":
    try:
        from . import _rhs_kernel as _ext
    except ImportError as exc:  # not built: the numpy reference serves
        IMPORT_ERROR = str(exc)
        if _REQUESTED == "c":
            raise ImportError(f"POWER_SIM_KERNEL=c but the compiled kernel is not built "
                              f"({exc}); run `make setup`") from exc

AVAILABLE = _ext is not None  # the compiled kernel is built and not turned off
BACKEND = "c" if AVAILABLE else "numpy"

# order of the integer dimensions passed to the C kernel (enum D_* in _rhs_kernel.c)
_DIMS = ("M", "G", "N", "n_x", "NL", "has_T2", "delta", "omega", "Ed", "VC", "Vf", "u0")


def _csc(W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Compressed columns of a dense matrix (y = x @ W column by column, rows ascending)."""
    cols, rows = np.nonzero(W.T)
    ptr = np.zeros(W.shape[1] + 1, dtype=np.int32)
    np.cumsum(np.bincount(cols, minlength=W.shape[1]), out=ptr[1:])
    return ptr, rows.astype(np.int32), np.ascontiguousarray(W[rows, cols], dtype=np.float64)


def resolve(backend: str | None) -> str:
    """The backend a model asked for (None: :data:`BACKEND`), checked."""
    if backend is None:
        return BACKEND
    if backend not in ("c", "numpy"):
        raise ValueError(f"backend {backend!r}: expected 'c' or 'numpy'")
    if backend == "c" and _ext is None:
        raise ValueError(f"backend 'c': the compiled kernel is not available "
                         f"({IMPORT_ERROR or 'POWER_SIM_KERNEL=numpy'}); run `make setup`")
    return backend


def prepare(model):
    """The C kernel's copy of a model's constants (None when the numpy path serves)."""
    if model.backend != "c":
        return None
    sl = model.sl
    assert sl["Eq"].start == sl["Ed"].stop, "the kernel reads E'q right after E'd"
    starts = {k: sl[k].start for k in ("delta", "omega", "Ed", "VC", "Vf", "u0")}
    sizes = {"M": model.M, "G": model.G, "N": model.N, "n_x": model.n_x, "NL": model.NL,
             "has_T2": int(model._has_T2)}
    dims = np.array([{**sizes, **starts}[k] for k in _DIMS], dtype=np.int32)
    idx = model.idx
    gsel = np.arange(model.M)[model._gsel]
    ix = np.concatenate([idx["Vre"][model.mpos], idx["Vim"][model.mpos],
                         idx["Vre"][model.lpos], idx["Vim"][model.lpos],
                         gsel, idx["omega"][model.gm]]).astype(np.int32)
    mats = [a for W in (model._W_stator, model._W_mach, model.Wn) for a in _csc(W)]
    return _ext.prepare(dims, ix, np.ascontiguousarray(model.Pmax, dtype=np.float64),
                        float(model.v2_min), *mats)


def coefficients(Pmc, ka, VREF, lim0, Rinv, k2, Pm0) -> np.ndarray:
    """The per-scenario constants packed as the C kernel reads them, (B, 4 M + 3 G)."""
    # C order: np.concatenate keeps the inputs' layout, which may be Fortran order
    return np.ascontiguousarray(np.concatenate(
        [Pmc, ka, VREF, np.zeros_like(Pmc) if lim0 is None else lim0, Rinv,
         np.zeros_like(Rinv) if k2 is None else k2, Pm0], axis=1), dtype=np.float64)


def rhs(kernel, z: np.ndarray, coef: np.ndarray, pq4: np.ndarray, n_out: int) -> np.ndarray:
    """f(z) (``n_out = n``) or its machine rows (``n_out = n_x``) from the C kernel."""
    z = np.ascontiguousarray(z, dtype=np.float64)
    out = np.empty((z.shape[0], n_out))
    _ext.rhs(kernel, z, coef, None if pq4 is None else np.ascontiguousarray(pq4), out)
    return out
