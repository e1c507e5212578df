"""Discrete inextensible hair on a moving mesh: variables, energy and observables.

The continuum free energy per hair (paper eq. freeEnergyZeroP; eq. freeEnergyZeroP3Db in 3D
with theta -> theta_Cassie), in units of gamma*L (2D, per unit depth) or gamma*Dy*L (3D), relative
to the fully suspended state F, with lambda = L/w and the root clamped at psi(0) = Omega:

    E = 1/(2 w^2) int_0^1 psi'(s)^2 ds - (1 - s0) cos(theta_shape) + |Lambda| - D,
    P1:  Lambda = D e_x - (r(1) - r(s0)),        P2:  |Lambda| = D - (x(1) - x(s0)),

with r'(s) = (sin psi, cos psi).

Discretisation (:class:`Mesh`). The mesh moves with s0 so that s0 is always a node: ``n_lower``
uniform segments of length h1 = s0/n_lower on [0, s0] and ``n_upper`` segments of length
h2 = (1 - s0)/n_upper on [s0, 1]. psi is piecewise linear between nodes and the bending energy
is sum dpsi^2/(2 w^2 h), exact for that psi. The positions r(s) entering Lambda use a rule:

* ``"trapezoid"`` (default): trapezoid rule on the nodal tangents (the discretisation of
  ``tests/reference_rod.py``). Cheapest gradient (measured at N = 64, batch of 128: 1.17 us
  per point, "midpoint" 1.29, "exact" 2.63); O(h^2).
* ``"midpoint"``: tangent at the mean angle of each segment; O(h^2), energy error 1-4x smaller
  than "trapezoid" at equal N in the four measured P1 cases, for a 10% dearer gradient.
* ``"exact"``: exact integral of (sin, cos) of the linear angle. Every term is then the exact
  continuum functional of the piecewise-linear psi: a Ritz (conforming) method whose minimum
  energy bounds the continuum minimum from above and decreases under nested refinement.

All three converge as O(h^2), so Richardson extrapolation in N applies
(:mod:`jaxhair.extrapolate`).

Why ``n_lower = 1`` is the default: the lower nodes enter only the bending term (Lambda involves
r(1) - r(s0) alone), so at any minimum psi is exactly linear on [0, s0] whatever ``n_lower`` is
(the continuum solution is linear there too). One lower segment is therefore exact, and every
other segment is spent on the elastica above s0.

Variables ``y`` (a flat vector of length ``1 + n_lower + n_upper``), chosen so that L-BFGS
iterations do not grow with N and the ends s0 = 0, 1 are regular points:

* ``y[0] = zeta`` with s0 = sin(zeta)^2, 1 - s0 = cos(zeta)^2. s0 stays in [0, 1] without
  constraints, and sqrt(h1) = sin(zeta)/sqrt(n_lower), sqrt(h2) = cos(zeta)/sqrt(n_upper) are
  analytic in zeta, so the energy is smooth through the ends. The ends are stationary points
  that L-BFGS reaches at a finite zeta (a non-degenerate quadratic minimum in zeta whenever
  dE/ds0 points out of [0, 1]) instead of iterating towards them forever.
* ``y[1:] = q``, scaled curvatures q_i = (psi_{i+1} - psi_i)/sqrt(h_i) (PHYSICS.md): the bending
  energy is sum q_i^2/(2 w^2), whose Hessian is I/w^2 for every N and every s0.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import pressure
from jaxhair.params import (
    HairParams,
    Scene,
    check_segments,
    pressure_value,
    root_angle,
    wetting_angles,
)

__all__ = [
    "RULES",
    "Mesh",
    "Observables",
    "contact_height",
    "encode",
    "energy",
    "free_variables",
    "increments",
    "interface_excess",
    "initial_guess",
    "mesh",
    "node_angles",
    "node_arclengths",
    "observables",
    "positions",
    "pressure_interface",
    "prolong",
    "rule_positions",
    "segment_sums",
    "sincos",
    "split",
]

RULES = ("trapezoid", "midpoint", "exact")


@dataclasses.dataclass(frozen=True)
class Mesh:
    """Static discretisation: segment counts below/above s0 and the position quadrature rule.

    Attributes:
        n_lower: segments on [0, s0] (>= 1); 1 is exact at a minimum (module docstring).
        n_upper: segments on [s0, 1] (>= 1).
        rule: position quadrature, ``"trapezoid"``, ``"midpoint"`` or ``"exact"`` (module
            docstring).
    """

    n_lower: int = 1
    n_upper: int = 63
    rule: Literal["trapezoid", "midpoint", "exact"] = "trapezoid"

    def __post_init__(self):
        if int(self.n_lower) < 1 or int(self.n_upper) < 1:
            raise ValueError(
                f"n_lower and n_upper must be >= 1, got {self.n_lower} and {self.n_upper}"
            )
        if self.rule not in RULES:
            raise ValueError(f"rule must be one of {RULES}, got {self.rule!r}")

    @property
    def n_segments(self) -> int:
        """Total segments per hair, N."""
        return self.n_lower + self.n_upper

    @property
    def n_vars(self) -> int:
        """Length of the variable vector y: zeta plus one scaled curvature per segment."""
        return 1 + self.n_lower + self.n_upper


def mesh(n_segments: int, *, n_lower: int = 1, rule: str = "trapezoid") -> Mesh:
    """Mesh with ``n_segments`` segments per hair in total, ``n_lower`` of them below s0
    (ValueError naming the parameter and its range otherwise, :func:`params.check_segments`)."""
    n_segments, n_lower = check_segments(n_segments, n_lower)
    if rule not in RULES:
        raise ValueError(f"rule = {rule!r} is outside the allowed values {RULES}")
    return Mesh(n_lower=n_lower, n_upper=n_segments - n_lower, rule=rule)


class Observables(NamedTuple):
    """Derived quantities of a discrete configuration (lengths in L, angles in rad).

    Attributes:
        s0: contact height on the neighbouring hair.
        psi0: psi(s0).
        psi_tip: psi(1).
        alpha: direction of the interface force on the tip from +z (atan2(Lambda_x, Lambda_z)
            for P1, pi/2 for P2; under pressure the arc's tangent at the tip, that angle plus
            the arc's half angle arcsin(c P / 2), c its chord: |Lambda| for P1, D - 2 x(1)
            for P2).
        lam: interface length |Lambda|.
        x_tip: x(1) - x(0), horizontal tip displacement.
        pinned: Gibbs pinning test alpha - psi_tip < theta_pin (paper eq. depin; anti-Cassie
            angle in 3D).
        touching: outside the model's validity: P2, the facing tips of a doublet overlap
            (2 x_tip >= D); P1, the tip reaches the next hair's contact point (x(1) - x(s0)
            >= D, the analytic core's ``SHAPE_CLEARANCE``); under pressure also where the arc
            meets hair n+1 from its dry side (contact angle there >= pi: the arc would cross
            the hair), no arc of radius 1/P spans the chord, or the arc crosses hair n or n+1
            anywhere along it (:func:`jaxhair.pressure.arc_crosses`); for P2 under pressure,
            where either arc does not fit, crosses a hair, meets a hair from its dry side, or
            (the tip arc) reaches the substrate.
        floods: under pressure, the interface arc (P2: the arc between the contact points
            s0) reaches the substrate (:func:`jaxhair.pressure.arc_lowest_z` < 0): the sag
            transition, the liquid wets the gap down to the substrate (P1: C, P2: U). False
            without pressure.
    """

    s0: jax.Array
    psi0: jax.Array
    psi_tip: jax.Array
    alpha: jax.Array
    lam: jax.Array
    x_tip: jax.Array
    pinned: jax.Array
    touching: jax.Array
    floods: jax.Array


def _sinc(x):
    """sin(x)/x as its Maclaurin polynomial through x^18 (Horner in x^2).

    Relative error below 2e-16 for |x| <= pi/2, i.e. for any segment turning by less than pi
    (x is half a segment's angle increment). A polynomial is exact-to-rounding there, has
    accurate derivatives of every order (autodiff of sin(x)/x loses ~eps/x^2 near 0) and costs
    a few multiply-adds instead of a sine and a division. Results with larger increments are
    flagged by the minimiser (``COARSE_MESH``, any |dpsi| > pi/2).
    """
    x2 = x * x
    acc = jnp.ones_like(x)
    for k in range(9, 0, -1):  # 1 - x^2/(2*3) (1 - x^2/(4*5) (1 - ...))
        acc = 1.0 - acc * x2 / ((2 * k) * (2 * k + 1))
    return acc


@jax.custom_jvp
def sincos(x):
    """(sin x, cos x), computed once and stored.

    XLA:CPU fuses elementwise producers into their consumers: without a barrier it recomputed
    these sines and cosines inside every kernel of the reverse pass that reads them (and the
    per-point sin/cos of zeta once per element of the (B, n) gradient). An optimisation
    barrier is stripped by the CPU compiler; a while loop is not, so the values are produced
    by a loop whose trip count (one) XLA cannot see statically. The derivative rule reuses
    the stored values; it is itself built on ``sincos``, so every order of forward and
    reverse differentiation (jax.grad, jax.jvp, jax.hessian) and vmap work
    (tests/test_discrete.py checks Hessians and parameter derivatives against differences).
    Measured (P1, N = 64, 512 points, loaded 2-core machine): the batched solve takes 82-105
    us/point with this store, 199-217 with plain jnp.sin/jnp.cos and 179-211 with an
    optimisation barrier; compilation time is about the same for all three.
    """
    x = jnp.asarray(x)  # also for Python scalars
    one = (x == x).any().astype(jnp.int32)  # 1 unless every entry is NaN: opaque to XLA
    nan = jnp.full_like(x, jnp.nan)  # an all-NaN input (zero trips) still gives NaN

    def body(carry):
        i, _, _ = carry
        return i + 1, jnp.sin(x), jnp.cos(x)

    _, s, c = jax.lax.while_loop(lambda c: c[0] < one, body, (jnp.int32(0), nan, nan))
    return s, c


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos(x)
    return (s, c), (c * dx, -s * dx)


def split(mesh: Mesh, y):
    """Split ``y`` into ``(zeta, q_lower, q_upper)``."""
    return y[0], y[1 : 1 + mesh.n_lower], y[1 + mesh.n_lower :]


def contact_height(y):
    """s0 = sin(zeta)^2 in [0, 1]."""
    return jnp.sin(y[0]) ** 2


def free_variables(mesh: Mesh, y, end_tol):
    """(free, end) of configuration ``y``: free[i] is False for the variables fixed at an end of
    s0; end is 0 (interior), -1 (s0 <= end_tol: zeta and the lower curvatures, whose segments
    have zero length, fixed) or +1 (s0 >= 1 - end_tol: zeta and the upper curvatures)."""
    s0 = contact_height(y)
    at1 = s0 >= 1.0 - end_tol
    at0 = (s0 <= end_tol) & ~at1
    idx = jnp.arange(mesh.n_vars)
    lower = (idx >= 1) & (idx < 1 + mesh.n_lower)
    upper = idx >= 1 + mesh.n_lower
    fixed = ((idx == 0) & (at0 | at1)) | (lower & at0) | (upper & at1)
    end = jnp.where(at0, -1, jnp.where(at1, 1, 0)).astype(jnp.int32)
    return ~fixed, end


def _increments(mesh: Mesh, y):
    """Angle increments psi_{i+1} - psi_i of the lower and upper segments, and h1, h2."""
    zeta, q_lo, q_up = split(mesh, y)
    sz, cz = sincos(zeta)
    d_lo = q_lo * (sz / math.sqrt(mesh.n_lower))  # q sqrt(h1), analytic in zeta
    d_up = q_up * (cz / math.sqrt(mesh.n_upper))
    return d_lo, d_up, sz * sz / mesh.n_lower, cz * cz / mesh.n_upper


def node_angles(scene: Scene, params: HairParams, mesh: Mesh, y):
    """psi at the N + 1 nodes (root first) [rad]; psi(0) = Omega (no Omega term if untilted)."""
    d_lo, d_up, _, _ = _increments(mesh, y)
    psi = jnp.concatenate([jnp.zeros((1,), y.dtype), jnp.cumsum(jnp.concatenate([d_lo, d_up]))])
    if scene.tilted:
        psi = psi + root_angle(scene, params)
    return psi


def node_arclengths(mesh: Mesh, y):
    """Arc length of the N + 1 nodes; node ``n_lower`` is s0 exactly, the last is 1."""
    s0 = contact_height(y)
    t_lo = jnp.arange(mesh.n_lower + 1, dtype=y.dtype) / mesh.n_lower
    t_up = jnp.arange(1, mesh.n_upper + 1, dtype=y.dtype) / mesh.n_upper
    return jnp.concatenate([s0 * t_lo, s0 + (1.0 - s0) * t_up])


def _segment_sums(psi, dpsi, rule, need_z=True):
    """sum over segments of the integrals of (sin psi, cos psi) per unit segment length."""
    if rule == "midpoint":
        s_mid, c_mid = sincos(0.5 * (psi[1:] + psi[:-1]))
        sx = jnp.sum(s_mid)
        sz = jnp.sum(c_mid) if need_z else None
    elif rule == "exact":
        # int_0^1 sin(a + b t) dt = sin(a + b/2) sinc(b/2): exact for linear psi on a segment.
        mid = 0.5 * (psi[1:] + psi[:-1])
        wgt = _sinc(0.5 * dpsi)
        s_mid, c_mid = sincos(mid)
        sx = jnp.sum(s_mid * wgt)
        sz = jnp.sum(c_mid * wgt) if need_z else None
    else:
        sin_n, cos_n = sincos(psi)
        sx = jnp.sum(sin_n) - 0.5 * (sin_n[0] + sin_n[-1])
        if need_z:
            sz = jnp.sum(cos_n) - 0.5 * (cos_n[0] + cos_n[-1])
        else:
            sz = None
    return sx, sz


def _upper_chord(scene, params, mesh, y, need_z=True):
    """(dx, dz) = r(1) - r(s0), plus the node angles."""
    psi = node_angles(scene, params, mesh, y)
    _, d_up, _, h2 = _increments(mesh, y)
    up = psi[mesh.n_lower :]
    sx, sz = _segment_sums(up, d_up, mesh.rule, need_z)
    return h2 * sx, (h2 * sz if need_z else None), psi


def _interface_excess(dx, dz, scene, params):
    """|Lambda| - D (paper eq. freeEnergyZeroP, definition of Lambda).

    P1 uses |Lambda| - D = (dx^2 - 2 D dx + dz^2)/(|Lambda| + D), free of the cancellation of
    sqrt(.) - D near the F state, where the energy itself goes to zero. P2: -dx (no D).
    """
    if scene.state == "P1":
        lam = jnp.sqrt((params.D - dx) ** 2 + dz**2)
        return (dx * dx - 2.0 * params.D * dx + dz * dz) / (lam + params.D)
    return -dx


def _interface_length(dx, dz, scene, params):
    """|Lambda| [L]."""
    if scene.state == "P1":
        return jnp.sqrt((params.D - dx) ** 2 + dz**2)
    return params.D - dx


def energy(scene: Scene, params: HairParams, mesh: Mesh, y):
    """Discrete free energy per hair (units gamma L; gamma Dy L in 3D), relative to F.

    Paper eq. freeEnergyZeroP (2D) and eq. freeEnergyZeroP3Db (3D, theta -> theta_Cassie via
    :func:`jaxhair.params.wetting_angles`). ``y`` is the flat variable vector described in the
    module docstring; ``scene`` and ``mesh`` are static, ``params`` traced (one point: scalar
    leaves). Only the terms the scene needs are traced: no Omega without tilt, no Cassie map in
    2D, no z-chord for P2.
    """
    theta_shape, _ = wetting_angles(scene, params)
    q = y[1:]
    bending = 0.5 * jnp.sum(q * q) / params.w**2
    wetting = -(jnp.cos(y[0]) ** 2) * jnp.cos(theta_shape)  # -(1 - s0) cos(theta)
    if scene.pressure:
        return bending + wetting + pressure_interface(scene, params, mesh, y)
    dx, dz, _ = _upper_chord(scene, params, mesh, y, need_z=scene.state == "P1")
    return bending + wetting + _interface_excess(dx, dz, scene, params)


def rule_positions(scene: Scene, params: HairParams, mesh: Mesh, y):
    """Node positions ``(x, z)`` (N + 1 each, root at the origin) with the mesh's rule on BOTH
    segment groups: the geometry the pressure energy sees (under pressure the dry lower part
    carries the load, so psi is not linear there and ``n_lower`` should grow with N)."""
    psi = node_angles(scene, params, mesh, y)
    d_lo, d_up, h1, h2 = _increments(mesh, y)
    n1 = mesh.n_lower
    lx, lz = _segment_vectors(psi[: n1 + 1], d_lo, mesh.rule)
    ux, uz = _segment_vectors(psi[n1:], d_up, mesh.rule)
    zero = jnp.zeros((1,), y.dtype)
    x = jnp.concatenate([zero, jnp.cumsum(jnp.concatenate([h1 * lx, h2 * ux]))])
    z = jnp.concatenate([zero, jnp.cumsum(jnp.concatenate([h1 * lz, h2 * uz]))])
    return x, z


def pressure_interface(scene: Scene, params: HairParams, mesh: Mesh, y):
    """Interface and pressure energy under a Laplace pressure, relative to F at the same P
    [gamma L per hair] (module :mod:`jaxhair.pressure`); equals the flat interface term
    (``|Lambda| - D``, P2: ``-(x(1) - x(s0))``) at P = 0.

    P1: the arc of radius 1/P from the tip of hair n to the contact point on hair n+1
    (``length - P x arc-chord area``) plus ``P int z dx`` along the chord and up the wetted part
    of hair n+1, minus the same for straight F hairs (``D g(P D/2) + P D cos(Omega)``).

    P2 (mirror-image pairs, period 2D, per hair half of it): the arc joining the facing tips
    (chord ``D - 2 x(1)`` at height z(1)) and the arc joining the contact points of the
    outward-leaning sides (chord ``D + 2 x(s0)`` at height z(s0)); the liquid's lower boundary
    runs along both chords and down and up the two wetted parts above s0, each contributing
    ``int_s0^1 z dx`` of this hair's polygon."""
    P = pressure_value(params)
    x, z = rule_positions(y=y, scene=scene, params=params, mesh=mesh)
    n1 = mesh.n_lower
    om = root_angle(scene, params)
    ref = pressure.arc_energy(params.D, P) + P * params.D * jnp.cos(om)
    if scene.state == "P2":
        c_tip, c_s0 = params.D - 2.0 * x[-1], params.D + 2.0 * x[n1]
        wetted = pressure.polyline_z_dx(x[n1:], z[n1:])
        path = z[-1] * c_tip + z[n1] * c_s0 + 2.0 * wetted
        arcs = pressure.arc_energy(c_tip, P) + pressure.arc_energy(c_s0, P)
        return 0.5 * (arcs + P * path) - ref
    xc, zc = params.D + x[n1], z[n1]  # contact point on hair n+1
    c = jnp.sqrt((xc - x[-1]) ** 2 + (zc - z[-1]) ** 2)
    area_path = pressure.chord_z_dx(x[-1], z[-1], xc, zc) + pressure.polyline_z_dx(
        params.D + x[n1:], z[n1:]
    )
    return pressure.arc_energy(c, P) + P * area_path - ref


def _doublet_arcs_cross(params, mesh, x, z, psi):
    """Under pressure, ``(crosses, floods)`` of the doublet: whether either arc crosses a hair
    (:func:`jaxhair.pressure.arc_crosses`, with the mirror hair at D - x; the tip arc also
    below the substrate), does not fit (chord > 2/|P|), or meets a hair from its dry side (at
    the tip the arc must leave on the hair's inner face, |psi_tip - phi_tip| < pi/2, at s0
    arrive on its outer face, psi0 + phi_s0 < pi/2, phi the arcs' half angles); and whether
    the arc between the contact points reaches the substrate (the lower gap floods: U).
    ``x, z``: the hair's node positions (:func:`rule_positions`)."""
    P = pressure_value(params)
    n1, tip = mesh.n_lower, mesh.n_segments
    c_tip, c_s0 = params.D - 2.0 * x[-1], params.D + 2.0 * x[n1]
    phi_tip = pressure.arc_half_angle(c_tip, P)
    phi_s0 = pressure.arc_half_angle(c_s0, P)
    bad = ~pressure.fits(c_tip, P) | ~pressure.fits(c_s0, P)
    bad = bad | (jnp.abs(psi[-1] - phi_tip) >= 0.5 * math.pi)
    bad = bad | (psi[n1] + phi_s0 >= 0.5 * math.pi)
    # tip gap: hair 0 to its mirror image rooted at D; s0 gap: the mirror image rooted at -D
    # (hair -1) to hair 0
    bad = bad | pressure.arc_crosses(x, z, tip, params.D - x, z, tip, P)
    bad = bad | pressure.arc_crosses(-params.D - x, z, n1, x, z, n1, P, substrate=False)
    floods = pressure.arc_lowest_z(-params.D - x[n1], z[n1], x[n1], z[n1], P) < 0.0
    return bad, floods


def observables(scene: Scene, params: HairParams, mesh: Mesh, y) -> Observables:
    """Derived quantities of configuration ``y`` (one point; vmap for batches)."""
    _, theta_pin = wetting_angles(scene, params)
    dx, dz, psi = _upper_chord(scene, params, mesh, y, need_z=True)
    lam = _interface_length(dx, dz, scene, params)
    crosses = False
    floods = jnp.zeros(jnp.shape(dx), bool)
    if scene.state == "P1":
        alpha = jnp.arctan2(params.D - dx, -dz)
        if scene.pressure:
            # the arc leaves the tip turned by its half angle from the chord (into the gas) and
            # arrives at the contact point turned the other way; there its contact angle
            # pi - alpha_end + psi0 must stay below pi, else the arc meets hair n+1 from the
            # dry side, i.e. it would cross the hair
            phi = pressure.arc_half_angle(lam, pressure_value(params))
            crosses = (math.pi - (alpha - phi) + psi[mesh.n_lower] >= math.pi) | ~pressure.fits(
                lam, pressure_value(params)
            )
            # and anywhere along the arc, through either hair; reaching the substrate (exact
            # lowest point) is the sag transition, not a crossing
            P = pressure_value(params)
            x_n, z_n = rule_positions(scene, params, mesh, y)
            n1, tip = mesh.n_lower, mesh.n_segments
            crosses = crosses | pressure.arc_crosses(
                x_n, z_n, tip, params.D + x_n, z_n, n1, P, substrate=False
            )
            floods = pressure.arc_lowest_z(x_n[-1], z_n[-1], params.D + x_n[n1], z_n[n1], P) < 0.0
            alpha = alpha + phi
    elif scene.pressure:
        # the tip arc leaves the tip turned down by its half angle from the horizontal chord
        x_n, z_n = rule_positions(scene, params, mesh, y)
        phi_tip = pressure.arc_half_angle(params.D - 2.0 * x_n[-1], pressure_value(params))
        alpha = 0.5 * math.pi + phi_tip
        crosses, floods = _doublet_arcs_cross(params, mesh, x_n, z_n, psi)
    else:
        alpha = jnp.full_like(dx, 0.5 * math.pi)
    d_lo, _, h1, _ = _increments(mesh, y)
    # below s0 psi is linear at a minimum: integrate that arc exactly whatever the rule
    lo_x, _ = _segment_sums(psi[: mesh.n_lower + 1], d_lo, "exact", need_z=False)
    x_tip = h1 * lo_x + dx
    psi_tip = psi[-1]
    if scene.state == "P2":
        touching = (2.0 * x_tip >= params.D) | crosses
    else:
        # the interface runs from the tip to the next hair's contact point, D - dx to the
        # right of it: at dx >= D it would run backwards (as analytic.SHAPE_CLEARANCE)
        touching = (dx >= params.D) | crosses
    return Observables(
        s0=contact_height(y),
        psi0=psi[mesh.n_lower],
        psi_tip=psi_tip,
        alpha=alpha,
        lam=lam,
        x_tip=x_tip,
        pinned=alpha - psi_tip < theta_pin,
        touching=touching,
        floods=floods,
    )


def _segment_vectors(psi, dpsi, rule):
    """Per-segment (x, z) displacement per unit segment length under ``rule``."""
    if rule == "trapezoid":
        s_n, c_n = sincos(psi)
        return 0.5 * (s_n[1:] + s_n[:-1]), 0.5 * (c_n[1:] + c_n[:-1])
    s_m, c_m = sincos(0.5 * (psi[1:] + psi[:-1]))
    if rule == "midpoint":
        return s_m, c_m
    wgt = _sinc(0.5 * dpsi)
    return s_m * wgt, c_m * wgt


def positions(scene: Scene, params: HairParams, mesh: Mesh, y):
    """Node positions ``(x, z)`` (each N + 1 long, root at the origin), lengths in L.

    Above s0 the segments use the mesh's rule (the geometry the energy sees); below s0, where
    psi is linear at a minimum, the circular arc is integrated exactly.
    """
    psi = node_angles(scene, params, mesh, y)
    d_lo, d_up, h1, h2 = _increments(mesh, y)
    n1 = mesh.n_lower
    lx, lz = _segment_vectors(psi[: n1 + 1], d_lo, "exact")
    ux, uz = _segment_vectors(psi[n1:], d_up, mesh.rule)
    ex = jnp.concatenate([h1 * lx, h2 * ux])
    ez = jnp.concatenate([h1 * lz, h2 * uz])
    zero = jnp.zeros((1,), y.dtype)
    return jnp.concatenate([zero, jnp.cumsum(ex)]), jnp.concatenate([zero, jnp.cumsum(ez)])


def encode(scene: Scene, params: HairParams, mesh: Mesh, psi, s0):
    """Variables ``y`` for node angles ``psi`` (N + 1, root first) at contact height ``s0``.

    The root value psi[0] is ignored (it is clamped to Omega). At s0 = 0 (or 1) the lower (upper)
    segments have zero length and their curvatures are set to 0, the minimising value.
    """
    psi = jnp.asarray(psi)
    s0 = jnp.clip(jnp.asarray(s0, psi.dtype), 0.0, 1.0)
    zeta = jnp.arcsin(jnp.sqrt(s0))
    omega = root_angle(scene, params) if scene.tilted else 0.0
    psi = psi.at[0].set(omega)
    dpsi = jnp.diff(psi)
    sq1 = jnp.sin(zeta) / math.sqrt(mesh.n_lower)
    sq2 = jnp.cos(zeta) / math.sqrt(mesh.n_upper)
    q_lo = jnp.where(sq1 > 0, dpsi[: mesh.n_lower] / jnp.where(sq1 > 0, sq1, 1.0), 0.0)
    q_up = jnp.where(sq2 > 0, dpsi[mesh.n_lower :] / jnp.where(sq2 > 0, sq2, 1.0), 0.0)
    return jnp.concatenate([zeta[None], q_lo, q_up])


def initial_guess(scene: Scene, params: HairParams, mesh: Mesh, s0=0.5, psi_fn=None):
    """Starting variables: contact height ``s0`` and psi(s) = ``psi_fn(s)`` at the nodes.

    ``psi_fn`` maps arc lengths to angles (e.g. ``lambda s: analytic.psi_profile(scene, params,
    s0, s)`` for an exact warm start); the default is the straight hair psi = Omega.
    """
    dtype = jnp.result_type(float)
    s0 = jnp.asarray(s0, dtype)
    zeta = jnp.arcsin(jnp.sqrt(jnp.clip(s0, 0.0, 1.0)))
    if psi_fn is None:
        return jnp.concatenate([zeta[None], jnp.zeros((mesh.n_segments,), dtype)])
    s = node_arclengths(mesh, zeta[None])
    return encode(scene, params, mesh, psi_fn(s), s0)


def prolong(scene: Scene, params: HairParams, coarse: Mesh, fine: Mesh, y):
    """Interpolate a solution on ``coarse`` to a starting point on ``fine`` (same s0).

    psi is piecewise linear on the coarse mesh, so sampling it at the fine nodes reproduces the
    coarse configuration whenever the fine nodes include the coarse ones.
    """
    psi_c = node_angles(scene, params, coarse, y)
    s_c = node_arclengths(coarse, y)
    s_f = node_arclengths(fine, y)
    # At s0 = 0 (1) the lower (upper) nodes coincide, but psi is constant across them there.
    psi_f = jnp.interp(s_f, s_c, psi_c)
    return encode(scene, params, fine, psi_f, contact_height(y))


# Public names of the building blocks that jaxhair.hessian differentiates piece by piece (the
# structured Hessian reuses the one home of each formula instead of writing it again).
increments = _increments
segment_sums = _segment_sums
interface_excess = _interface_excess
