"""Gibbs margins of the pinned contacts of a periodic cell (KKT multipliers), and the checks
that every interface arc stays inside its gap and above the substrate (:mod:`jaxhair.chain`)."""

from __future__ import annotations

import jax.numpy as jnp

from jaxhair import pressure
from jaxhair.chain.cell import (
    ChainSpec,
    HairGeometry,
    _chord,
    geometry,
)
from jaxhair.params import HairParams, Scene, pressure_value, wetting_angles

__all__ = [
    "gap_arcs_clear",
    "gap_floods",
    "pinning",
]


# ---------------------------------------------------------------- pinning (KKT multipliers)


def _end_pulls(g_left: HairGeometry, g_right: HairGeometry, spec: ChainSpec, params):
    """Unit pulls of a gap's interface on hair n at a_n and on hair n + 1 at b_n: along the
    chord without pressure; under pressure along the arc's end tangents, each turned from the
    chord by arcsin(c P / 2) towards the bulge (the right of the directed chord for P > 0)."""
    dx, dz = _chord(g_left, g_right)
    norm = jnp.sqrt((params.D + dx) ** 2 + dz**2)
    ux, uz = (params.D + dx) / norm, dz / norm
    if not spec.pressure:
        return (ux, uz), (-ux, -uz)
    phi = pressure.arc_half_angle(norm, pressure_value(params))
    cp, sp = jnp.cos(phi), jnp.sin(phi)
    nx, nz = uz, -ux  # right normal of the chord
    return (cp * ux + sp * nx, cp * uz + sp * nz), (-(cp * ux - sp * nx), -(cp * uz - sp * nz))


def pinning(x_cell, spec: ChainSpec, params: HairParams):
    """Gibbs margins ``theta_pin - beta`` [rad] of one periodic cell, two per gap (end a, then
    end b), NaN where that end is free or the gap flooded. beta is the angle between the
    interface's pull on the tip and the hair tangent there (under pressure the arc's end
    tangent); a positive margin means the bound c <= 1 holds with the right multiplier sign
    (dE/dc = cos(theta) - cos(beta) < 0 in 2D), a negative one that the contact depins."""
    _, theta_pin = wetting_angles(Scene(three_d=spec.three_d), params)
    geo = geometry(x_cell, spec, params)
    out = []
    for j, gap in enumerate(spec.gaps):
        if gap.flooded:
            out += [jnp.nan, jnp.nan]
            continue
        gl, gr = geo[j], geo[(j + 1) % spec.n_hairs]
        pull_a, pull_b = _end_pulls(gl, gr, spec, params)
        pa, pb = gl.psi[gl.node[1]], gr.psi[gr.node[0]]
        cos_beta = (
            pull_a[0] * jnp.sin(pa) + pull_a[1] * jnp.cos(pa),
            pull_b[0] * jnp.sin(pb) + pull_b[1] * jnp.cos(pb),
        )
        for kind, cb in zip((gap.a, gap.b), cos_beta, strict=True):
            beta = jnp.arccos(jnp.clip(cb, -1.0, 1.0))
            out.append(theta_pin - beta if kind == "tip" else jnp.nan)
    return jnp.stack([jnp.asarray(v, x_cell.dtype) for v in out])


def gap_arcs_clear(x_cell, spec: ChainSpec, params: HairParams, n_arc: int = 33):
    """Whether every interface of one periodic cell stays inside its gap: True unless an arc
    (radius 1/P, sampled at ``n_arc`` points) crosses hair n or hair n + 1 anywhere
    (:func:`jaxhair.pressure.arc_crosses`; reaching the substrate is :func:`gap_floods`), or
    leaves one of its ends on the wrong side of the hair (the pull at a_n not on hair n's
    right, at b_n not on hair n + 1's left: the arc meets the hair from its dry side, e.g. a
    bent F tip with psi_tip + 90 deg + beta > 180 deg, where the Gibbs angle would wrap past
    pi). Always True without pressure (the zero-pressure chain is not checked, module
    docstring)."""
    if not spec.pressure:
        return jnp.ones((), bool)
    geo = geometry(x_cell, spec, params)
    P = pressure_value(params)
    clear = jnp.ones((), bool)
    for j, gap in enumerate(spec.gaps):
        if gap.flooded:
            continue
        gl, gr = geo[j], geo[(j + 1) % spec.n_hairs]
        hit = pressure.arc_crosses(
            gl.x, gl.z, gl.node[1], params.D + gr.x, gr.z, gr.node[0], P, n_arc, substrate=False
        )
        pull_a, pull_b = _end_pulls(gl, gr, spec, params)
        pa, pb = gl.psi[gl.node[1]], gr.psi[gr.node[0]]
        # right normal of a hair with tangent (sin psi, cos psi) is (cos psi, -sin psi)
        hit = hit | (pull_a[0] * jnp.cos(pa) - pull_a[1] * jnp.sin(pa) <= 0.0)
        hit = hit | (pull_b[0] * jnp.cos(pb) - pull_b[1] * jnp.sin(pb) >= 0.0)
        clear = clear & ~hit
    return clear


def gap_floods(x_cell, spec: ChainSpec, params: HairParams):
    """Per gap of one periodic cell (flooded gaps: False), whether its interface arc reaches the
    substrate (:func:`jaxhair.pressure.arc_lowest_z` < 0, exact): the sag transition, after
    which the liquid wets that gap down to the substrate (a P1 or F row: C; the doublet's
    lower gap: U). All False without pressure."""
    out = []
    geo = geometry(x_cell, spec, params)
    for j, gap in enumerate(spec.gaps):
        if gap.flooded or not spec.pressure:
            out.append(jnp.zeros((), bool))
            continue
        gl, gr = geo[j], geo[(j + 1) % spec.n_hairs]
        ia, ib = gl.node[1], gr.node[0]
        low = pressure.arc_lowest_z(
            gl.x[ia], gl.z[ia], params.D + gr.x[ib], gr.z[ib], pressure_value(params)
        )
        out.append(low < 0.0)
    return jnp.stack(out)
