"""Derivatives of solutions and design problems on the analytic core (singlet P1).

Everything here is built on the exact fixed-s0 shape (:mod:`jaxhair.analytic`) and differentiates
by the implicit function theorem (IFT): a root ``x(p)`` of a residual ``r(x; p) = 0`` has
``dx/dp = -r_p / r_x``. Where the denominator ``r_x`` vanishes (a fold) the derivative diverges;
the functions below detect this and return a flag and NaN instead of a huge number.

Angles are radians, lengths in the hair length L; 3D scenes use the Cassie angle in the shape and
the anti-Cassie angle in the pinning test (paper eqs. hairCassie, hairantiCassie) and report Young
angles theta_Y. Only the singlet P1 is designed; of the doublet, the U -> C line is covered by
:func:`boundary_sensitivity`.

How derivatives are formed: roots are located without gradients (the bracketed solvers of
:mod:`jaxhair.boundaries` and :mod:`jaxhair.roots`, or a batched multisection here), then
re-attached to the parameters by one IFT step ``x - r(x; p) / r_x`` (value unchanged, derivative
``-r_p / r_x``) or, at stationary points (folds), by the envelope theorem. Partials of theta_eq
and of the pinning margin come from forward-mode autodiff through the exact shape. Where an
s0-derivative only serves as an IFT denominator (inside the design objectives), or a second
derivative is needed (the fold's own s0), it is a central difference with step 1e-5 of exact
values or exact first derivatives (~1e-9 relative); this keeps compile times down.

Sensitivities
-------------
* :func:`equilibrium_sensitivity` -- at each equilibrium s0 of F(s0): ``d s0/d theta_Y =
  (d theta_shape/d theta_Y) / (d theta_eq/d s0)`` and ``d s0/d(w, D, omega, a/Dy)``. At a fold of
  theta_eq(s0) (``|d theta_eq/d s0| < fold_tol``) these diverge: ``near_fold`` is set and the
  derivatives are NaN.
* :func:`boundary_sensitivity` -- the Young angle of a boundary point and its derivatives in the
  curve parameter (``at``: w, or s0 on the depinning curve) and in D, omega, a/Dy, for the fold
  (P1 -> F), s0 -> 0 collapse, depinning, cusp and U -> C; ``singular`` where the IFT denominator
  of the boundary's own root vanishes.

Design problems (each result carries a fresh forward verification at the optimum: analytic
equilibria and sweep verdicts, and a discrete solve, jaxhair.minimise at N = 128 + the Hessian of
jaxhair.implicit)
-----------------------------------------------------------------------------------------------
* :func:`p1_window` -- at a design (w, D, omega) and material theta_Y: the lower and upper Young
  angles of the P1 metastability window around theta_Y, the signed soft-min margin, the energy
  barrier P1 -> C and the clearance between neighbouring hairs.
* :func:`robust_suspension` -- optax (Adam) maximisation of the margin (plus an optional barrier
  term) over hair length (w = L/lambda), spacing D and tilt omega.
* :func:`most_repellent` -- optax maximisation of the P1's large-drop apparent angle
  (cos theta* = -1 - E_P1/D, :mod:`jaxhair.apparent`) over w, D and tilt on a (hydrophilic)
  material, keeping a margin to the P1 window's boundaries.
* :func:`most_hydrophilic` -- optax minimisation of the cusp Young angle (the lowest theta_Y with a
  metastable P1) over D and tilt, subject to neighbouring hairs not touching, 2D and 3D.
* :func:`cusp_point` -- the cusp for any tilt, 2D or 3D (depinning at s0 = 0).

Modules (split by job; this package re-exports them, old import paths included)
-------------------------------------------------------------------------------
* :mod:`jaxhair.design.sensitivity` -- equilibrium and boundary sensitivities, the cusp.
* :mod:`jaxhair.design.window` -- the P1 window at a design.
* :mod:`jaxhair.design.optimise` -- the optimisers, one Adam best-so-far loop, and their frozen,
  validated configurations :class:`RobustConfig` and :class:`CuspConfig`.
* :mod:`jaxhair.design.verify` -- forward verification, typed records with ``.ok``
  (:class:`WindowVerification`, :class:`CuspVerification`).
* ``jaxhair.design._common`` -- shared scalar building blocks.
"""

from __future__ import annotations

from jaxhair.design._common import (  # noqa: F401 (old import paths of private names too)
    _FD_STEP,
    _W_CUSP_GRID,
    DEFAULT_FOLD_TOL,
    DEG,
    _attach,
    _clearance,
    _energy_from_shape,
    _fields,
    _multisolve,
    _pin_angle,
    _profile,
    _profile_jvp,
    _refine,
    _safe,
    _shape,
    _shape_angle,
    _softmin,
    _teq_margin,
    _tscene,
    _vectorize,
    _x_upper_from_shape,
    _young,
)
from jaxhair.design.optimise import (  # noqa: F401 (old import paths of private names too)
    CuspConfig,
    HydrophilicDesign,
    RobustConfig,
    RobustDesign,
    _clearance_penalty,
    _cusp_value_and_grad,
    _from_design,
    _robust_value_and_grad,
    _to_design,
    most_hydrophilic,
    most_repellent,
    robust_suspension,
)
from jaxhair.design.sensitivity import (  # noqa: F401 (old import paths of private names too)
    BOUNDARIES,
    BoundarySensitivity,
    CuspPoint,
    EquilibriumSensitivity,
    Partials,
    _boundary_sensitivity,
    _cusp_scalar,
    boundary_sensitivity,
    cusp_point,
    equilibrium_sensitivity,
    hair_clearance,
)
from jaxhair.design.verify import (  # noqa: F401 (old import paths of private names too)
    _DISCRETE_N,
    _DISCRETE_OPTIONS,
    _DISCRETE_THETA_TOL,
    _N_VERIFY_THETA,
    _N_VERIFY_W,
    CuspVerification,
    Verification,
    WindowVerification,
    _discrete_check,
    _discrete_cusp_check,
    _discrete_solve,
    _hair_gap,
    _polyline,
    _segment_distance,
    _stable_pinned,
    _verdict,
    _verify_cusp,
    _verify_window,
)
from jaxhair.design.window import (  # noqa: F401 (old import paths of private names too)
    P1Window,
    _window_scalar,
    p1_window,
)

__all__ = [
    "CuspConfig",
    "CuspVerification",
    "RobustConfig",
    "Verification",
    "WindowVerification",
    "BoundarySensitivity",
    "CuspPoint",
    "DEFAULT_FOLD_TOL",
    "EquilibriumSensitivity",
    "HydrophilicDesign",
    "P1Window",
    "Partials",
    "RobustDesign",
    "boundary_sensitivity",
    "cusp_point",
    "equilibrium_sensitivity",
    "hair_clearance",
    "most_hydrophilic",
    "most_repellent",
    "p1_window",
    "robust_suspension",
]
