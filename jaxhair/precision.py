"""Precision guards: what float32 can and cannot decide (host side, never inside ``jit``).

jaxhair follows the dtype of its inputs; without ``jax_enable_x64`` everything runs in float32.
Values are then still accurate to a few float32 roundings (``benchmarks/EXTREMES.md`` has the
measurements), but a *verdict* -- is this equilibrium stable, is this point a minimum -- rests on
the sign of a quantity that goes through zero at every phase boundary (d theta_eq/d s0, the
smallest Hessian eigenvalue). In float32 that sign is noise within a band of width ~eps32 x
(scale of the quantity) around the boundary. :func:`warn_float32_verdict` is called by the
functions that return verdicts; it warns once per process with :class:`Float32VerdictWarning`.
:func:`hessian_verdict_reliable` says, per point, whether a Hessian sign test clears that band.
"""

from __future__ import annotations

import warnings

import numpy as np

__all__ = [
    "EPS32",
    "HESSIAN_BAND",
    "SLOPE_BAND",
    "Float32VerdictWarning",
    "hessian_verdict_reliable",
    "is_low_precision",
    "slope_verdict_reliable",
    "warn_float32_verdict",
]

# float32 machine epsilon (2^-23): the unit of the rounding bands below.
EPS32 = float(np.finfo(np.float32).eps)
# Rounding band of the smallest eigenvalue of a float32 Hessian of the discrete energy, in units
# of EPS32 * max|H_ij| (max |H_ij| ~ 1/w^2 + O(1)). Measured (benchmarks/bench_extremes.py
# --float32, N = 32, benchmarks/EXTREMES.md): |lambda_min(float32) - lambda_min(float64)| /
# (EPS32 max|H|) is at most 1.3 over 100 P1/F/C minima and 0.25 at the F end; the float32 sign
# was wrong only at |lambda_min| = 5e-9 max|H| (0.04 EPS32 max|H|). 16 leaves a factor > 10 for
# larger N and other scenes.
HESSIAN_BAND = 16.0
# Largest float32 error of d theta_eq / d s0 measured at 100 analytic equilibria (8e-6 rad per
# unit s0, w in [0.3, 3]); below about this |slope| the float32 stability verdict is noise.
SLOPE_BAND = 1e-5

_WARNED = {"float32": False}


class Float32VerdictWarning(UserWarning):
    """A stability/minimum verdict was requested from a float32 computation."""


def is_low_precision(*arrays) -> bool:
    """True if any of ``arrays`` (or dtypes) is a floating type narrower than float64."""
    for a in arrays:
        dt = a if isinstance(a, np.dtype) else getattr(a, "dtype", None)
        if dt is None:
            dt = np.asarray(a).dtype
        dt = np.dtype(dt)
        if dt.kind == "f" and dt.itemsize < 8:
            return True
    return False


def warn_float32_verdict(*arrays, what: str = "a stability verdict", stacklevel: int = 2) -> bool:
    """Warn (once per process) if a verdict is computed in float32; returns whether the inputs
    are low precision (so callers may also mark results). Host side only: pass the concrete
    arrays (or their dtypes) the verdict is computed from, outside ``jit``.

    The warning says where float32 verdicts become unreliable: within a band of relative width
    ~``HESSIAN_BAND * EPS32`` (Hessian eigenvalues, in units of max|H_ij|) or ``SLOPE_BAND``
    rad per unit s0 (d theta_eq / d s0) of a phase boundary.
    """
    low = is_low_precision(*arrays)
    if low and not _WARNED["float32"]:
        _WARNED["float32"] = True
        warnings.warn(
            f"jaxhair: {what} was requested in float32. Values stay accurate to a few 1e-6, "
            "but a stability verdict is the sign of a quantity that vanishes at phase "
            f"boundaries: it is unreliable where the smallest Hessian eigenvalue is below "
            f"~{HESSIAN_BAND * EPS32:.1e} x max|H_ij| or |d theta_eq/d s0| below "
            f"~{SLOPE_BAND:.0e} rad. "
            "Enable float64 (jax.config.update('jax_enable_x64', True)) for verdicts near "
            "boundaries. (This warning is shown once per process.)",
            Float32VerdictWarning,
            stacklevel=stacklevel + 1,
        )
    return low


def slope_verdict_reliable(dtheta_ds0, dtype) -> np.ndarray:
    """Per equilibrium: whether the sign of ``dtheta_ds0`` (d theta_eq/d s0, rad per unit s0;
    stable iff > 0, paper eq. stabilityYoung) is decided in ``dtype``: ``|slope| > SLOPE_BAND``
    scaled by eps(dtype)/EPS32 (so ~1e-14 in float64)."""
    eps = float(np.finfo(np.dtype(dtype)).eps)
    return np.abs(np.asarray(dtheta_ds0, float)) > SLOPE_BAND * eps / EPS32


def hessian_verdict_reliable(eig_min, h_max, dtype) -> np.ndarray:
    """Per point: whether the sign of the smallest Hessian eigenvalue ``eig_min`` is decided in
    ``dtype``, i.e. ``|eig_min| > HESSIAN_BAND * eps(dtype) * h_max`` with ``h_max`` the largest
    |H_ij| (same units as the Hessian, gamma L per unit variable^2). Always True in float64 above
    its own (much narrower) band."""
    eps = float(np.finfo(np.dtype(dtype)).eps)
    return np.abs(np.asarray(eig_min, float)) > HESSIAN_BAND * eps * np.asarray(h_max, float)


def _reset_warning_state():
    """Forget that the warning was shown (for tests of the once-per-process behaviour)."""
    _WARNED["float32"] = False
