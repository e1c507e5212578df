"""The P1 metastability window at a design (w, D, omega) and material theta_Y: lower and upper
Young angles, the signed soft-min margin, the energy barrier P1 -> C and the hair clearance."""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import analytic, apparent
from jaxhair.design._common import (
    _FD_STEP,
    DEG,
    _attach,
    _energy_from_shape,
    _multisolve,
    _profile,
    _shape,
    _shape_angle,
    _softmin,
    _teq_margin,
    _vectorize,
    _x_upper_from_shape,
    _young,
)

__all__ = [
    "P1Window",
    "p1_window",
]

# ============================================================== the P1 window at a design


class P1Window(NamedTuple):
    """Metastability window of the singlet around a Young angle theta_Y at a design (w, D, omega).

    The P1 at theta_Y is the first upward crossing s_star of theta_eq(s0) = theta_shape (stable,
    eq. stabilityYoung). Following its branch down in s0, it ends at ``s_lo``: the last depinning
    point below s_star (tip pinning lost, eq. depin), a local minimum of theta_eq (lower fold), or
    s0 = 0 (collapse); up in s0 at ``s_hi``: the fold (max of theta_eq, P1 -> F), a depinning point,
    or s0 = 1 (F). theta_lo/theta_hi are the Young angles at these ends: the P1 boundaries crossed
    by changing the material at this design.

    Attributes:
        theta_lo, theta_hi: lower and upper boundary Young angles [rad].
        lo_kind: 0 collapse (s0 -> 0), 1 depinning, 2 lower fold.
        hi_kind: 0 fold (P1 -> F), 1 depinning, 2 F end (s0 -> 1).
        s_star, s_lo, s_hi: contact points of the P1 and of the two ends.
        exists: a stable, pinned P1 exists at theta_Y.
        margin_lo, margin_hi: theta_Y - theta_lo and theta_hi - theta_Y [rad].
        margin: signed soft-min distance [rad] to the nearest boundary,
            ``-tau log(exp(-margin_lo/tau) + exp(-margin_hi/tau))`` (<= min, within tau log 2)
            when the P1 exists; when it does not, a negative distance: theta_Y - theta_eq_min
            (below every equilibrium), theta_eq_max - theta_Y (above the fold), or minus the
            pinning margin at s_star (equilibrium exists but depinned).
        barrier: F(s_lo) - F(s_star) [gamma L; gamma Dy L in 3D]: the free-energy barrier from P1
            to the end of its branch on the way to C. F(s0) decreases on [0, s_star] (theta_eq <
            theta there), so this is the maximum of F between P1 and where the reduced path
            reaches C (s0 = 0, or the depinning point, past which nothing holds the interface).
        clearance: :func:`hair_clearance` at s_star (tip of hair n to hair n+1, less 2a/L).
        energy: F(s_star), the P1's free energy per hair relative to F [gamma L; gamma Dy L in
            3D] (NaN where the P1 does not exist).
        apparent_angle: the large-drop apparent angle of that P1 [rad],
            cos = -1 - energy / D (:func:`jaxhair.apparent.apparent_angle`, clamped to [0, pi];
            NaN where the P1 does not exist).
    """

    theta_lo: jax.Array
    theta_hi: jax.Array
    lo_kind: jax.Array
    hi_kind: jax.Array
    s_star: jax.Array
    s_lo: jax.Array
    s_hi: jax.Array
    exists: jax.Array
    margin_lo: jax.Array
    margin_hi: jax.Array
    margin: jax.Array
    barrier: jax.Array
    clearance: jax.Array
    energy: jax.Array
    apparent_angle: jax.Array


def _window_scalar(three_d, n_scan, theta_y, w, D, omega, a, a_over_L, tau):
    dtype = jnp.result_type(w, float)
    sg = jax.lax.stop_gradient
    th_s_live = _shape_angle(three_d, theta_y, a)
    ths, ws, Ds, oms, as_ = (sg(x) for x in (th_s_live, w, D, omega, a))

    # ---- scan and the P1 itself (first upward crossing of theta_eq = theta_shape)
    grid = jnp.linspace(0.0, 1.0, n_scan + 1, dtype=dtype)
    teq_g = _shape("P1", grid, ws, Ds, oms)
    teq_g = jnp.where(teq_g.ok, analytic.shape_theta_eq(teq_g), jnp.nan)
    v = teq_g - ths
    fin = jnp.isfinite(v[:-1] + v[1:])
    up = (v[:-1] < 0) & (v[1:] >= 0) & fin
    has_up = jnp.any(up)
    i = jnp.argmax(up)

    # ---- one batched multisection (no derivatives: the slope is a central difference):
    # P0 the P1 itself in its cell [g_i, g_i+1]; P1/P2 margin/slope roots below the cell
    # (grids run downward, so the first change is the last one); P3/P4 margin/slope above the
    # cell; P5/P6 margin/slope inside the cell (classified against s_star afterwards).
    n_sub = 13
    t = jnp.linspace(0.0, 1.0, n_sub, dtype=dtype)
    g_lo, g_hi = grid[i], grid[i + 1]
    below = g_lo * (1.0 - t)
    above = g_hi + (1.0 - 1e-7 - g_hi) * t
    cell = g_lo + (g_hi - g_lo) * t
    grids = jnp.stack([cell, below, below, above, above, cell, cell])
    kind = jnp.array([0, 1, 2, 1, 2, 1, 2])[:, None]  # 0 theta_eq - theta, 1 margin, 2 slope
    hs = 1e-6

    def res(pts):
        p_up, p_dn = jnp.minimum(pts + hs, 1.0), jnp.maximum(pts - hs, 0.0)
        teq, m = _profile(
            "P1", three_d, jnp.concatenate([pts, p_up, p_dn], axis=1), ws, Ds, oms, as_
        )
        n = pts.shape[1]
        slope = (teq[:, n : 2 * n] - teq[:, 2 * n :]) / (p_up - p_dn)
        return jnp.where(kind == 0, teq[:, :n] - ths, jnp.where(kind == 1, m[:, :n], slope))

    xs, found = _multisolve(res, grids, n_rounds=8)
    s_star = xs[0]
    in_dep, in_fold = xs[5], xs[6]
    f_in_dep, f_in_fold = found[5], found[6]
    # a root inside the P1's own cell is nearer to s_star than any outside it
    dep_below, dep_above = f_in_dep & (in_dep < s_star), f_in_dep & (in_dep > s_star)
    fold_below, fold_above = f_in_fold & (in_fold < s_star), f_in_fold & (in_fold > s_star)
    f_dep_lo, dep_lo = dep_below | found[1], jnp.where(dep_below, in_dep, xs[1])
    f_fold_lo, fold_lo = fold_below | found[2], jnp.where(fold_below, in_fold, xs[2])
    f_dep_hi, dep_hi = dep_above | found[3], jnp.where(dep_above, in_dep, xs[3])
    f_fold_hi, fold_hi = fold_above | found[4], jnp.where(fold_above, in_fold, xs[4])

    s_dep_lo = jnp.where(f_dep_lo, dep_lo, 0.0)
    s_fold_lo = jnp.where(f_fold_lo, fold_lo, 0.0)
    lo_is_dep = f_dep_lo & (s_dep_lo >= s_fold_lo)
    lo_is_fold = f_fold_lo & ~lo_is_dep
    s_lo = jnp.where(lo_is_dep, s_dep_lo, jnp.where(lo_is_fold, s_fold_lo, 0.0))
    lo_kind = jnp.where(lo_is_dep, 1, jnp.where(lo_is_fold, 2, 0))

    s_dep_hi = jnp.where(f_dep_hi, dep_hi, 1.0)
    s_fold_hi = jnp.where(f_fold_hi, fold_hi, 1.0)
    hi_is_dep = f_dep_hi & (s_dep_hi < s_fold_hi)
    hi_is_fold = f_fold_hi & ~hi_is_dep
    s_hi = jnp.where(hi_is_dep, s_dep_hi, jnp.where(hi_is_fold, s_fold_hi, 1.0))
    hi_kind = jnp.where(hi_is_dep, 1, jnp.where(hi_is_fold, 0, 2))

    t_fin = jnp.where(jnp.isfinite(teq_g), teq_g, jnp.nan)
    s_max = grid[jnp.nanargmax(t_fin)]
    s_min = grid[jnp.nanargmin(t_fin)]

    # ---- one live batched solve: the five points, plus s_star, s_lo, s_hi +- h (central
    # differences in s0, without gradients); then first-order re-attachment: roots by the IFT,
    # folds by the envelope theorem
    h = _FD_STEP
    three = jnp.stack([s_star, s_lo, s_hi])
    up_, dn_ = jnp.minimum(three + h, 1.0), jnp.maximum(three - h, 0.0)
    pts_l = jnp.concatenate([jnp.stack([s_star, s_lo, s_hi, s_max, s_min]), up_, dn_])
    sh_l = _shape("P1", pts_l, w, D, omega)
    t_l, m_l = _teq_margin(three_d, sh_l, a)
    sel = jnp.array([0, 5, 8, 1])  # s_star, s_star +- h (clearance), s_lo (energy)
    x_l = _x_upper_from_shape(jax.tree_util.tree_map(lambda x: x[sel], sh_l), pts_l[sel], w)
    span = up_ - dn_
    dt_sg = sg((t_l[5:8] - t_l[8:11]) / span)
    dm_sg = sg((m_l[5:8] - m_l[8:11]) / span)
    dx_star = sg((x_l[1] - x_l[2]) / span[0])
    s_star_l = _attach(s_star, t_l[0] - th_s_live, dt_sg[0])
    s_lo_l = jnp.where(lo_is_dep, _attach(s_lo, m_l[1], dm_sg[1]), s_lo)
    s_hi_l = jnp.where(hi_is_dep, _attach(s_hi, m_l[2], dm_sg[2]), s_hi)
    t_lo = t_l[1] + dt_sg[1] * (s_lo_l - s_lo)
    t_hi = t_l[2] + dt_sg[2] * (s_hi_l - s_hi)
    y = _young(three_d, jnp.stack([t_lo, t_hi, t_l[3], t_l[4]]), a)
    theta_lo, theta_hi = y[0], y[1]
    m_lo = theta_y - theta_lo
    m_hi = theta_hi - theta_y
    d_star = s_star_l - s_star
    m_star = m_l[0] + dm_sg[0] * d_star
    exists = has_up & (m_star < 0)

    # ---- signed distance where the P1 does not exist
    all_below = jnp.all(jnp.where(jnp.isfinite(v), v < 0, True))  # theta above every theta_eq
    margin_none = jnp.where(has_up, -m_star, jnp.where(all_below, y[2] - theta_y, theta_y - y[3]))
    margin = jnp.where(exists, _softmin(m_lo, m_hi, tau), margin_none)

    # ---- energy barrier (dF/ds0 = cos theta - cos theta_eq: zero at s_star) and clearance
    f = _energy_from_shape(
        jax.tree_util.tree_map(lambda x: x[:2], sh_l), pts_l[:2], w, D, th_s_live
    )
    f_lo = f[1] + sg(jnp.cos(ths) - jnp.cos(t_l[1])) * (s_lo_l - s_lo)
    barrier = jnp.where(exists, f_lo - f[0], 0.0)
    # F(s_star) is stationary in s0 (dF/ds0 = cos theta - cos theta_eq = 0): f[0] needs no
    # re-attachment for its first derivatives
    energy = jnp.where(exists, f[0], jnp.nan)
    theta_app = jnp.where(exists, apparent.apparent_angle(f[0], D).theta_app, jnp.nan)
    clearance = D - (x_l[0] + dx_star * d_star) - 2.0 * a_over_L
    return P1Window(
        theta_lo=theta_lo,
        theta_hi=theta_hi,
        lo_kind=lo_kind,
        hi_kind=hi_kind,
        s_star=s_star_l,
        s_lo=s_lo_l,
        s_hi=s_hi_l,
        exists=exists,
        margin_lo=m_lo,
        margin_hi=m_hi,
        margin=margin,
        barrier=barrier,
        clearance=clearance,
        energy=energy,
        apparent_angle=theta_app,
    )


@partial(jax.jit, static_argnames=("three_d", "n_scan"))
def p1_window(
    theta_y, w, D, omega=0.0, a_over_dy=0.0, a_over_L=0.0, *, tau=DEG, three_d=False, n_scan=64
) -> P1Window:
    """The P1 metastability window around ``theta_y`` at the design (w, D, omega) (see
    :class:`P1Window`). Inputs broadcast; every output is differentiable (IFT) in theta_y, w, D,
    omega, a/Dy, a/L. ``tau`` [rad] is the soft-min width of ``margin``. The window is read along
    the P1's own branch of theta_eq(s0): boundaries are exact roots (depinning) or stationary
    points (folds) of the analytic solution, refined from an ``n_scan``-interval scan."""
    return _vectorize(
        lambda *x: _window_scalar(three_d, n_scan, *x),
        theta_y,
        w,
        D,
        omega,
        a_over_dy,
        a_over_L,
        tau,
    )
