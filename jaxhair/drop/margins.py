"""Where a drop can stay: the Gibbs margins at its two edges and at every gap end under it, the
touch-down of its cap on the next hair, and the sag of its gap arcs to the substrate (model:
:mod:`jaxhair.drop`). Angles in rad; a margin >= 0 holds, < 0 fails."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import pressure
from jaxhair.drop import cap
from jaxhair.drop.model import (
    DropLayout,
    _contacts,
    cap_angle,
    contact_positions,
    features,
    hair_contacts,
    sliding,
    tips,
)
from jaxhair.params import HairParams

__all__ = ["Margins", "margins"]


class Margins(NamedTuple):
    """The drop's free-surface angles, its pressure and its margins [rad, gamma/L, L].

    Attributes:
        phi: the cap's half-angle (between its chord and the arc at either end).
        pressure: P = 2 sin(phi) / c, the curvature of every arc of the drop (its Laplace
            pressure, the Lagrange multiplier of the area constraint).
        theta_left, theta_right: apparent angles, the free surface's angle to the substrate
            plane at each edge, measured through the liquid.
        advance_left, advance_right: theta_Y + pi/2 - theta_top; < 0: the contact passes the tip
            and slides down the edge hair's outer face (the edge advances). theta_top is the
            free surface's angle, through the liquid, to the tip's inner normal.
        recede_left, recede_right: chi - (2 theta_Y - pi), chi the angle through the liquid
            between the free surface and the edge gap's arc at the edge tip; < 0: the two
            contacts meet on the tip, which dewets (the edge recedes by one hair). Where the
            edge gap's contact on the edge hair slides (its inner face wet below the tip):
            theta_top - theta_Y + pi/2; < 0: the cap's contact passes round the tip onto the
            wet inner face (the edge recedes).
        touch_left, touch_right: distance from the outer neighbour's tip to the cap's circle
            [L] where that tip lies on the cap's side of its chord, +inf otherwise (and for a
            drop at the end of the row); < 0: the cap has touched down on it (advance).
        gaps: (M - 1, 2) Gibbs margins theta_Y - beta at both ends (a, b) of every gap under
            the drop whose contact is pinned at its tip (NaN elsewhere: outside the drop, and
            sliding contacts, which sit where the arc meets the hair at theta_Y); beta is the
            angle between the gap arc's pull and the hair tangent at the tip, and < 0 means that
            end slides down into the gap (it depins: F -> P1, P1 -> P2).
        contacts: (M - 1, 2) arc lengths of every gap's two contacts [L] (1 at a pinned tip;
            the solver keeps sliding ones in [0, 1]: at 1 one has climbed back to its tip, at 0
            it reached the root).
        floods: (M - 1,) the gap's arc reaches the substrate (exact lowest point below z = 0),
            or one of its sliding contacts reached the hair's root.
    """

    phi: jax.Array
    pressure: jax.Array
    theta_left: jax.Array
    theta_right: jax.Array
    advance_left: jax.Array
    advance_right: jax.Array
    recede_left: jax.Array
    recede_right: jax.Array
    touch_left: jax.Array
    touch_right: jax.Array
    gaps: jax.Array
    contacts: jax.Array
    floods: jax.Array


def _rot(vx, vz, a):
    """(vx, vz) turned counterclockwise by ``a``."""
    c, s = jnp.cos(a), jnp.sin(a)
    return vx * c - vz * s, vx * s + vz * c


def _angle(ax, az, bx, bz):
    """Angle from a to b, counterclockwise, in (-pi, pi]."""
    return jnp.arctan2(ax * bz - az * bx, ax * bx + az * bz)


def _edge(t, u_cap, u_gap, theta):
    """Margins (advance, recede) of a LEFT edge (the drop to the right of its hair) with hair
    tangent ``t``, the cap's pull ``u_cap`` and the edge gap arc's pull ``u_gap`` at the tip.
    The tip is the vanishing-radius limit of a rounded end: each contact sits where its own
    interface meets the surface at theta_Y, the cap's at polar angle theta_top - theta_Y from the
    hair's axis, which is on the tip while it lies within 90 deg of the axis toward the outside
    (beyond: the outer face wets) and above the gap arc's contact, at theta_Y - pi + (the arc's
    angle to the normal) (at it: the liquid on the tip is gone). Returns (advance, recede,
    theta_top)."""
    n_in = (t[1], -t[0])  # the hair's right normal, toward the drop
    theta_top = _angle(n_in[0], n_in[1], *u_cap)
    theta_top = jnp.mod(theta_top + 0.5 * jnp.pi, 2.0 * jnp.pi) - 0.5 * jnp.pi
    chi = jnp.mod(_angle(*u_gap, *u_cap), 2.0 * jnp.pi)
    return theta + 0.5 * jnp.pi - theta_top, chi - (2.0 * theta - jnp.pi), theta_top


def _touch(tx, tz, cx, cz, radius, ax, az, nx, nz, exists):
    """Distance of a tip from the cap's circle where it lies on the cap's side of the chord."""
    side = (tx - ax) * nx + (tz - az) * nz
    dist = jnp.sqrt((tx - cx) ** 2 + (tz - cz) ** 2) - radius
    return jnp.where(exists & (side > 0.0), dist, jnp.inf)


def margins(q, params: HairParams, where: DropLayout, phi=None, contacts=None) -> Margins:
    """The drop's angles, pressure and margins (:class:`Margins`) at ``q`` and the gaps'
    ``contacts`` (default every gap end at its tip); ``phi`` defaults to
    :func:`jaxhair.drop.cap_angle`."""
    contacts = _contacts(q, contacts)
    if phi is None:
        phi = cap_angle(q, params, where, contacts)
    theta = params.theta
    t = tips(q, params)
    xa, za, xb, zb = contact_positions(features(q, contacts, params, where), params.D)
    xl, zl = jnp.dot(where.left, t.x), jnp.dot(where.left, t.z)
    xr, zr = jnp.dot(where.right, t.x), jnp.dot(where.right, t.z)
    psil, psir = jnp.dot(where.left, t.psi), jnp.dot(where.right, t.psi)
    c = jnp.sqrt((xr - xl) ** 2 + (zr - zl) ** 2)
    ex, ez = (xr - xl) / c, (zr - zl) / c
    kappa = cap.cap_curvature(c, phi)

    # every gap's chord and its arc's pulls on both contacts (the arc bulges to the chord's right)
    dxg, dzg = xb - xa, zb - za
    cg = jnp.sqrt(dxg * dxg + dzg * dzg)
    alpha = pressure.arc_half_angle(cg, kappa)
    pax, paz = _rot(dxg / cg, dzg / cg, -alpha)
    pbx, pbz = _rot(-dxg / cg, -dzg / cg, alpha)
    sin_l, cos_l = jnp.sin(t.psi[:-1]), jnp.cos(t.psi[:-1])
    sin_r, cos_r = jnp.sin(t.psi[1:]), jnp.cos(t.psi[1:])
    beta_a = jnp.arccos(jnp.clip(pax * sin_l + paz * cos_l, -1.0, 1.0))
    beta_b = jnp.arccos(jnp.clip(pbx * sin_r + pbz * cos_r, -1.0, 1.0))
    under = where.under > 0.5
    pinned = ~sliding(where)
    gibbs = jnp.stack([theta - beta_a, theta - beta_b], axis=-1)
    gaps = jnp.where(under[:, None] & pinned, gibbs, jnp.nan)
    c_right, c_left = hair_contacts(contacts, where)
    at = jnp.stack([c_right[:-1], c_left[1:]], axis=-1)
    low = pressure.arc_lowest_z(xa, za, xb, zb, kappa)
    floods = under & ((low < 0.0) | jnp.any(at <= 0.0, axis=-1))

    # the cap's pulls at its two ends
    ucl = _rot(ex, ez, phi)
    ucr = _rot(-ex, -ez, -phi)
    # the edge gaps' pulls at the edge tips: end a of gap i_left, end b of gap i_right - 1
    left_gap = where.left[:-1]
    right_gap = where.right[1:]
    ugl = (jnp.dot(left_gap, pax), jnp.dot(left_gap, paz))
    ugr = (jnp.dot(right_gap, pbx), jnp.dot(right_gap, pbz))
    adv_l, rec_l, top_l = _edge((jnp.sin(psil), jnp.cos(psil)), ucl, ugl, theta)
    # the right edge in the mirror image x -> -x, where it is a left edge
    mirror = lambda v: (-v[0], v[1])  # noqa: E731
    adv_r, rec_r, top_r = _edge((-jnp.sin(psir), jnp.cos(psir)), mirror(ucr), mirror(ugr), theta)
    # an edge hair wet on its inner face: the cap's contact passes round the tip onto it
    rec_l = jnp.where(jnp.dot(left_gap, where.free_a) > 0.5, top_l - theta + 0.5 * jnp.pi, rec_l)
    rec_r = jnp.where(jnp.dot(right_gap, where.free_b) > 0.5, top_r - theta + 0.5 * jnp.pi, rec_r)
    theta_left = jnp.arctan2(ucl[1], ucl[0])
    theta_right = jnp.arctan2(ucr[1], -ucr[0])

    # touch-down of the cap on the outer neighbours' tips
    radius = 1.0 / kappa
    nx, nz = -ez, ex  # the chord's left normal: the side the cap bulges to
    mx, mz = 0.5 * (xl + xr), 0.5 * (zl + zr)
    cx, cz = mx - radius * jnp.cos(phi) * nx, mz - radius * jnp.cos(phi) * nz
    outer_l = jnp.concatenate([where.left[1:], jnp.zeros((1,), q.dtype)])  # one-hot of i_left - 1
    outer_r = jnp.concatenate([jnp.zeros((1,), q.dtype), where.right[:-1]])
    has_l, has_r = jnp.sum(outer_l) > 0.5, jnp.sum(outer_r) > 0.5
    touch_l = _touch(
        jnp.dot(outer_l, t.x), jnp.dot(outer_l, t.z), cx, cz, radius, xl, zl, nx, nz, has_l
    )
    touch_r = _touch(
        jnp.dot(outer_r, t.x), jnp.dot(outer_r, t.z), cx, cz, radius, xl, zl, nx, nz, has_r
    )
    return Margins(
        phi,
        kappa,
        theta_left,
        theta_right,
        adv_l,
        adv_r,
        rec_l,
        rec_r,
        touch_l,
        touch_r,
        gaps,
        at,
        floods,
    )
