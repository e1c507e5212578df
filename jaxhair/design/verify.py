"""Fresh forward verification of a design (host side): analytic equilibria and verdicts, the
barrier, hair-to-hair distances, and a discrete solve (jaxhair.minimise at N = 128 and the
Hessian of jaxhair.implicit)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import analytic, boundaries, discrete, implicit, minimise
from jaxhair.closed_forms import (
    cassie_angle,
    cusp,
    young_from_cassie,
)
from jaxhair.design._common import (
    DEG,
    _shape_angle,
    _tscene,
)
from jaxhair.params import HairParams, Scene
from jaxhair.verdicts import analytic_verdict_grid

__all__ = ["CuspVerification", "Verification", "WindowVerification"]


class Verification(Mapping):
    """A forward-verification record: a read-only mapping of its findings (numbers, lists,
    flags; ``record["hairs_clear"]`` as before) with ``.ok``, true when none of the record's
    ``CHECKS`` is False (a check that could not be made is None and does not fail)."""

    CHECKS: tuple = ()

    def __init__(self, data):
        self._data = dict(data)

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def __repr__(self):
        return f"{type(self).__name__}(ok={self.ok}, {self._data!r})"

    @property
    def ok(self) -> bool:
        return bool(self._data) and all(self._data.get(k) is not False for k in self.CHECKS)


class WindowVerification(Verification):
    """Verification of a :func:`jaxhair.design.robust_suspension` design (see
    :class:`jaxhair.design.RobustDesign`)."""

    CHECKS = (
        "equilibrium_matches_design",
        "verdict_agrees",
        "barrier_agrees",
        "hairs_clear",
        "discrete_ok",
    )


class CuspVerification(Verification):
    """Verification of a :func:`jaxhair.design.most_hydrophilic` design."""

    CHECKS = (
        "p1_above_cusp",
        "no_p1_below_cusp",
        "matches_depinning_curve",
        "matches_closed_form_cusp",
        "hairs_clear",
        "discrete_ok",
    )


# ============================================================== forward verification (host)


def _polyline(state, s0, w, D, omega, n=801):
    s = jnp.linspace(0.0, 1.0, n)
    p = HairParams(theta=0.0, w=jnp.asarray(w), D=jnp.asarray(D), omega=jnp.asarray(omega))
    psi = analytic.psi_profile(_tscene(state), p, s0, s)
    x, z = analytic.hair_curve(psi, s)
    return np.asarray(x), np.asarray(z)


def _segment_distance(p, q):
    """Minimum distance between two polylines p, q (arrays (n, 2)), by point-segment distances."""

    def point_seg(pts, a, b):
        ab = b - a
        t = np.clip(
            ((pts[:, None, :] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1
        )
        proj = a + t[..., None] * ab
        return np.sqrt(((pts[:, None, :] - proj) ** 2).sum(-1)).min()

    return min(point_seg(p, q[:-1], q[1:]), point_seg(q, p[:-1], p[1:]))


def _hair_gap(s0, w, D, omega):
    """Minimum distance between hair n and hair n+1 (its copy shifted by D) of the P1 shape, and
    whether the tip lies above the contact point (geometric consistency)."""
    x, z = _polyline("P1", s0, w, D, omega)
    p = np.stack([x, z], 1)
    q = p + np.array([D, 0.0])
    i0 = int(round(float(s0) * (len(x) - 1)))
    return float(_segment_distance(p, q)), bool(z[-1] > z[i0]), float(z.min())


_N_VERIFY_W = 15  # verdict rows (w around the design, the middle one exactly at it)
_N_VERIFY_THETA = 5


def _verdict(three_d, thetas, ws, D, omega, a):
    """Fresh analytic verdict on a (15 w) x (5 theta) grid; shapes fixed so it compiles once."""
    sc = Scene("P1", tilted=True, three_d=three_d)
    p = HairParams(
        theta=jnp.asarray(thetas, float),
        w=jnp.asarray(ws, float),
        D=jnp.asarray(D, float),
        omega=jnp.asarray(omega, float),
        a_over_dy=jnp.asarray(a, float),
    )
    return analytic_verdict_grid(sc, p, n_s0=513)


def _stable_pinned(three_d, theta, w, D, omega, a):
    """Stable, pinned equilibria s0 (analytic.equilibria at one scalar point: the values only, so
    no derivative program is compiled for the check)."""
    sc = Scene("P1", tilted=True, three_d=three_d)
    p = HairParams(*(jnp.asarray(x, float) for x in (theta, w, D, omega, a)))
    eq = analytic.equilibria(sc, p)
    good = np.asarray(eq.stable & eq.pinned)
    return np.asarray(eq.s0)[good]


_DISCRETE_N = 128  # segments of the verification mesh (O(h^2) errors, see below)
# accepted discretisation shift of the equilibrium, in the shape angle: |d theta_eq/d s0| x
# |s0_discrete - s0_analytic| [rad]. Half the 0.5 deg offset from the cusp at which the cusp
# designs are checked, so the discrete P1 is on the same side of the boundary; measured
# 1e-5 - 1.2e-3 rad at N = 128 (4x less than at N = 64; largest for floppy, strongly tilted
# hairs: 2D w = 3.4, omega = -27 deg: 1.0e-3; 3D w = 12.2, omega = -26.6 deg: 1.2e-3).
_DISCRETE_THETA_TOL = 0.25 * DEG
_DISCRETE_OPTIONS = minimise.SolverOptions(hessian_check="none")  # Hessian checked below


@partial(jax.jit, static_argnums=(0, 1))
def _discrete_solve(scene, mesh, params, s_ref):
    """Start from the analytic shape at s_ref, minimise_point, implicit.solution: one executable
    (one compilation per scene)."""

    def psi_fn(s):
        return analytic.psi_profile(scene, params, s_ref, s)

    y0 = discrete.initial_guess(scene, params, mesh, s_ref, psi_fn=psi_fn)
    return implicit.minimise_differentiable(scene, params, mesh, y0, options=_DISCRETE_OPTIONS)


def _discrete_check(three_d, theta_y, w, D, omega, a, s_ref):
    """Fresh discrete forward solve at a design point: jaxhair.minimise.minimise_point (N = 128,
    started from the analytic shape at ``s_ref``), then the dense Hessian of
    jaxhair.implicit.solution (one jitted call of jaxhair.implicit.minimise_differentiable). The
    check passes when the minimiser converged to an interior P1 with pinned tip, the Hessian is
    positive definite (smallest eigenvalue > 0: a strict local minimum, not just stationary), no
    fold flag is raised, and s0 agrees with the analytic equilibrium ``s_ref`` up to a shift
    of the equilibrium angle |d theta_eq/d s0| |s0 - s_ref| < ``_DISCRETE_THETA_TOL`` (s0 itself
    can differ by a large fraction where the P1 sits at s0 ~ 1e-3, next to the cusp)."""
    sc = Scene("P1", tilted=True, three_d=three_d)
    p = HairParams(*(jnp.asarray(x, float) for x in (theta_y, w, D, omega, a)))
    mesh = discrete.mesh(_DISCRETE_N)
    s_ref = float(s_ref)
    res, sol = _discrete_solve(sc, mesh, p, jnp.asarray(s_ref, float))
    out = {
        "discrete_N": _DISCRETE_N,
        "discrete_converged": bool(res.converged),
        "discrete_state": minimise.state_name(res.state),
        "discrete_s0": float(res.s0),
        "discrete_s0_error": abs(float(res.s0) - s_ref),
        "discrete_energy": float(res.energy),
        "discrete_pinned": bool(res.pinned),
        "discrete_eig_min": float(sol.eig_min),
        "discrete_dtheta_eq_ds0": float(sol.dtheta_eq_ds0),
        "discrete_near_fold": bool(sol.near_fold),
        "discrete_reason": implicit.implicit_reason(sol.reason),
    }
    out["discrete_theta_shift"] = abs(out["discrete_dtheta_eq_ds0"]) * out["discrete_s0_error"]
    out["discrete_ok"] = bool(
        out["discrete_converged"]
        and out["discrete_state"] == "P1"
        and out["discrete_pinned"]
        and out["discrete_eig_min"] > 0
        and not out["discrete_near_fold"]
        and out["discrete_theta_shift"] < _DISCRETE_THETA_TOL
    )
    return out


def _verify_window(three_d, theta_y, w, D, omega, a, a_over_L, win, delta=0.5 * DEG):
    """Fresh forward solve at a design: the equilibria (root search + stability + pinning) at
    theta_Y, and the sweep verdict just inside / outside both window ends (middle row of a
    15-row w grid spanning w/1.1 .. 1.1 w, i.e. exactly at the design)."""
    s_eq = _stable_pinned(three_d, theta_y, w, D, omega, a)
    s_star = float(win.s_star)
    match = len(s_eq) > 0 and float(np.min(np.abs(s_eq - s_star))) < 1e-6
    lo, hi = float(win.theta_lo), float(win.theta_hi)
    thetas = np.array([lo - delta, lo + delta, float(theta_y), hi - delta, hi + delta])
    expect = np.array([False, True, True, True, False])
    keep = (thetas > 0) & (thetas < math.pi)
    if int(win.hi_kind) == 2:  # the window ends continuously at F: P1 merges with s0 = 1
        keep[-1] = False
    ws = w * np.geomspace(1 / 1.1, 1.1, _N_VERIFY_W)
    verdict = _verdict(three_d, np.where(keep, thetas, theta_y), ws, D, omega, a)
    mid = _N_VERIFY_W // 2
    meta = np.asarray(verdict.partial_metastable)[mid]
    agree = bool(np.all((meta == expect)[keep]))
    gap, consistent, zmin = _hair_gap(s_star, w, D, omega)
    sc = Scene("P1", tilted=True, three_d=three_d)
    p = HairParams(*(jnp.asarray(x, float) for x in (theta_y, w, D, omega, a)))
    f = np.asarray(analytic.free_energy(sc, p, jnp.asarray([float(win.s_lo), s_star])))
    barrier = float(f[0] - f[1])
    return WindowVerification(
        {
            "equilibria_s0_stable_pinned": s_eq.tolist(),
            "barrier_forward": barrier,
            "barrier_agrees": abs(barrier - float(win.barrier)) < 1e-8,
            "equilibrium_matches_design": bool(match),
            "verdict_thetas_deg": np.degrees(thetas).tolist(),
            "verdict_partial_metastable": meta.tolist(),
            "verdict_expected": expect.tolist(),
            "verdict_checked": keep.tolist(),
            "verdict_agrees": agree,
            "verdict_s0_at_theta_y": float(np.asarray(verdict.s0)[mid, 2]),
            "verdict_w_range_metastable_at_theta_y": bool(
                np.asarray(verdict.partial_metastable)[:, 2].all()
            ),
            "min_hair_distance": gap,
            "tip_above_contact": consistent,
            "hairs_clear": consistent and gap > 2.0 * a_over_L,
            "hair_min_z": zmin,
            **_discrete_check(three_d, theta_y, w, D, omega, a, s_star),
        }
    )


def _discrete_cusp_check(three_d, theta_c, w_c, D, omega, a, delta, th_above, s_eq):
    """The discrete solve at the P1 just above the cusp: at the Young angle whose shape angle is
    ``delta`` above the cusp's (= theta_c + delta in 2D). In 3D near theta_Y = 0 the Cassie map
    is flat, and theta_c + delta in theta_Y would sit only ~1e-5 rad above the cusp in the shape
    angle (the analytic P1 then at s0 ~ 1e-6), below the discretisation error of any mesh."""
    if three_d:
        t_shape = float(cassie_angle(jnp.asarray(theta_c), jnp.asarray(a))) + delta
        th = float(young_from_cassie(jnp.asarray(t_shape), jnp.asarray(a)))
        s_eq = _stable_pinned(three_d, th, w_c, D, omega, a)
    else:
        th = th_above
    if not len(s_eq):
        return {"discrete_ok": False, "discrete_theta_y": th}
    # the stable, pinned root nearest s0 = 0 (the P1 born at the cusp)
    out = _discrete_check(three_d, th, w_c, D, omega, a, float(np.min(s_eq)))
    return {"discrete_theta_y": th, "discrete_s0_analytic": float(np.min(s_eq)), **out}


def _verify_cusp(three_d, theta_c, w_c, D, omega, a, a_over_L, delta=0.5 * DEG):
    """Fresh forward solve at a cusp design: a stable pinned P1 just above the cusp at w_cusp
    (equilibria); no metastable P1 just below it on a 15-point w grid w_c/3.3 .. 3.3 w_c (sweep
    verdict); the s0 = 0 point of the depinning curve equals the cusp; hairs clear."""
    th_above = theta_c + delta
    s_eq = _stable_pinned(three_d, th_above, w_c, D, omega, a)
    ws = w_c * np.geomspace(1 / 3.3, 3.3, _N_VERIFY_W)
    thetas = np.array([max(theta_c - delta, 1e-3), th_above, theta_c + 2 * delta])
    thetas = np.concatenate([thetas, theta_c + np.array([4.0, 8.0]) * delta])
    meta = np.asarray(_verdict(three_d, thetas, ws, D, omega, a).partial_metastable)
    # the curve's value only (boundary_sensitivity would compile its derivatives as well)
    dep = boundaries.depinning_curve(
        Scene("P1", tilted=True, three_d=three_d), jnp.zeros(1), D, omega, a
    )
    dep_ok = bool(np.asarray(dep.valid)[0])
    dep_theta = float(np.asarray(dep.theta)[0]) if dep_ok else float("nan")
    gap, consistent, zmin = _hair_gap(0.0, w_c, D, omega)
    closed = None
    if not three_d and omega == 0.0:
        closed = abs(float(cusp(jnp.asarray(D, float))[0]) - theta_c) < 1e-9
    # a cusp within delta of theta_Y = 0 (3D with strong tilt) leaves no Young angle below it
    below_ok = (not bool(meta[:, 0].any())) if theta_c - delta > 0 else None
    return CuspVerification(
        {
            "p1_above_cusp": len(s_eq) > 0,
            "equilibria_s0_above_cusp": s_eq.tolist(),
            "verdict_w": ws.tolist(),
            "verdict_thetas_deg": np.degrees(thetas).tolist(),
            "verdict_any_metastable_per_theta": meta.any(axis=0).tolist(),
            "no_p1_below_cusp": below_ok,
            "matches_closed_form_cusp": closed,
            "depinning_curve_theta_at_s0_0": dep_theta,
            # compared in the shape angle: next to theta_Y = 0 the inverse Cassie map amplifies
            # root tolerances (theta_C - theta_C(0) ~ theta_Y^2; measured at theta_Y = 1.2e-3 rad:
            # 1.1e-4 rad apart in theta_Y, 2.5e-7 rad in theta_C); in 2D the two are the same
            "matches_depinning_curve": (not dep_ok)
            or abs(float(_shape_angle(three_d, dep_theta, a) - _shape_angle(three_d, theta_c, a)))
            < 1e-6,
            "min_hair_distance": gap,
            "tip_above_contact": consistent,
            "hair_min_z": zmin,
            "hairs_clear": consistent and gap > 2.0 * a_over_L and zmin > -1e-9,
            **_discrete_cusp_check(three_d, theta_c, w_c, D, omega, a, delta, th_above, s_eq),
        }
    )
