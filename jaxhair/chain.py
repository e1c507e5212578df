"""A periodic chain of independently bending hairs, and the stability of its periodic states
against perturbations of every wavelength along the row (paper, end of Sec. Singlets).

Model (2D; lengths in L, energies in gamma L, angles in rad; PHYSICS.md conventions). Hairs
n = 0 .. M-1 are rooted at (n D, 0), periodic (hair M is hair 0 shifted by M D). Hair n has its
own tangent angle psi_n(s), clamped at psi_n(0) = Omega. Gap n (between hairs n and n+1) holds a
straight interface from arc length a_n on hair n (its right side) to arc length b_n on hair n+1
(its left side); s = 1 is the tip. With r_n(s) the position relative to hair n's root,

    E = sum_n (1/(2 w^2)) int_0^1 psi_n'^2 ds                              (bending)
      + sum_n (|Lambda_n| - D),   Lambda_n = r_{n+1}(b_n) + D e_x - r_n(a_n)  (interface)
      - cos(theta) sum_n [(1 - a_n) + (1 - b_{n-1})]                      (wetted hair sides)

relative to the fully suspended state F (a = b = 1, straight hairs). The liquid lies above each
interface, so hair n is wet on its right side above a_n and on its left side above b_{n-1}.
A *flooded* gap (the lower gaps of the unzipped state U) has no interface: liquid fills it down
to the substrate, its contacts sit at the roots (a = b = 0) and it contributes -D (1 + cos theta)
in place of |Lambda| - D. With ``ChainSpec.three_d`` theta in the energy is the Cassie angle and
the pinning test uses the anti-Cassie angle (:func:`jaxhair.params.wetting_angles`).

Contacts and bounds. Each gap end is statically ``"tip"`` (pinned at s = 1, the bound a, b <= 1
active) or ``"free"`` (a variable in (0, 1)). A pinned contact is a KKT bound: the state is a
minimum only if the multiplier has the right sign, dE/da < 0 at a = 1. In 2D
dE/da = cos(theta) - cos(beta), beta the angle between the interface's pull on the tip and the hair
tangent there (alpha - psi_tip for P1, pi/2 - psi_tip for the doublet), so the sign condition is
the Gibbs criterion beta < theta (paper eq. depin); :func:`pinning` returns theta_pin - beta. At a
strongly active bound the critical cone has da = 0, so second-order stability involves the free
variables only, and the Hessian below is taken in those.

Cells. :func:`p1_spec` (M = 1, gap (tip, free): the singlet, b = s0), :func:`p2_spec` (M = 2,
gap 0 (tip, tip), gap 1 (free, free): the doublet with mirror-image hairs), :func:`q1_spec`
(both contacts free: Q1), :func:`u_spec` (the doublet with its s0-gap flooded: U), or any
:class:`ChainSpec`; F is ``ChainSpec((Gap("tip", "tip"),), ((n,),))``. A chain is ``K`` copies
of a cell; its variables are an array ``(K, spec.n_vars)``.

Discretisation. Each hair is cut at its free contacts (0, 1 or 2; with two, ``ChainSpec.lower``
says statically whose is lower) into pieces with a static number of uniform segments each. The
pieces move with the contacts, so every contact is a node and the energy is smooth in it. psi is
piecewise linear; the bending term sum dpsi^2/(2 w^2 h) is exact for it; positions use the
midpoint rule (tangent at the mean angle of each segment), O(h^2); with one hair per cell the
energy is exactly :func:`jaxhair.discrete.energy` with ``rule="midpoint"``. Variables per hair:
its free contact coordinates (plain arc length, lower first), then one scaled curvature
q_i = dpsi_i / sqrt(h_i) per segment (PHYSICS.md), so the bending Hessian is I/w^2 on any mesh and
the Hessian's eigenvalues are those of the second variation in the metric int dpsi'^2 ds + dc^2,
which converge as N grows. Limits: a free contact must stay strictly inside its interval
(0 < c_lower < c_upper < 1); it cannot reach a bound or pass the other contact (switching a
contact between ``"free"`` and ``"tip"`` is another static spec); hairs are not checked for
crossing each other, nor (without pressure) for crossing the interface.

Laplace pressure (``ChainSpec.pressure``; P = p L / gamma, module :mod:`jaxhair.pressure`). Every
interface is the arc of radius 1/P on its chord, bulging into the gas for P > 0, and the energy
adds -P x (liquid area). With the area measured from a fixed level, gap n contributes

    c g(c P / 2) + P int_path z dx - [D g(P D / 2) + P D cos(Omega)]      (in place of |Lambda| - D)

where c is the chord, c g(cP/2) = arc length - P x (arc-chord area) (:func:`jaxhair.pressure.
arc_energy`), and the path bounds the liquid from below: from the tip of hair n down its wetted
right side to a_n, along the chord, up the wetted left side of hair n + 1 to its tip (for a
flooded gap: down hair n to its root, along the substrate, up hair n + 1; plus -D cos(theta)).
The bracket is F's value (straight hairs, arcs between the tips). The pressure loads on wetted
hair sides and tips come from autodiff of this energy; with one hair per cell it is exactly
:func:`jaxhair.discrete.energy` of ``Scene(pressure=True)`` with ``rule="midpoint"``. The Gibbs
margins use the arc's tangent at each end (turned from the chord by arcsin(c P / 2) towards the
bulge), and :func:`stability` also asks that every arc stays inside its gap (crossing no hair,
no end on a hair's dry side: :func:`gap_arcs_clear`) and above the substrate
(:func:`gap_floods`: the sag transition, after which that gap floods).

Stability. The chain energy is sum_c f(X_c, X_{c+1}), f the energy of cell c (its hairs and
gaps, the last gap reaching the first hair of cell c + 1), so at a periodic state its Hessian is
block-circulant with nearest-cell coupling and block-diagonalises over Bloch wavenumbers k (per
cell) into

    H(k) = A + Z + C e^{ik} + C^T e^{-ik},     [[A, C], [C^T, Z]] = Hessian of f(X, Y) at X = Y.

A chain of K cells has exactly the spectra of H(2 pi j / K), j = 0 .. K-1. k = 0 is the periodic
problem (for P1 the single-hair test d theta_eq/d s0 > 0); H(-k) = conj(H(k)), so k in [0, pi]
suffices; H(0) and H(pi) are real.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from functools import partial
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import analytic, laplace, pressure
from jaxhair.closed_forms import young_from_cassie
from jaxhair.discrete import sincos
from jaxhair.params import HairParams, Scene, pressure_value, wetting_angles

__all__ = [
    "ChainSpec",
    "CriticalPoint",
    "Contact",
    "Gap",
    "HairGeometry",
    "HairLayout",
    "Polished",
    "Stability",
    "bloch_hessian",
    "bloch_spectrum",
    "cell_blocks",
    "cell_energy",
    "chain_hessian",
    "chain_wavenumbers",
    "contacts_ok",
    "edge_spectra",
    "edges_at_contact",
    "encode_hair",
    "energy",
    "f_spec",
    "f_stability",
    "from_analytic",
    "from_f_solution",
    "from_u_start",
    "gap_arcs_clear",
    "gap_floods",
    "geometry",
    "node_arclengths",
    "p1_spec",
    "p2_spec",
    "periodic_stability",
    "pinning",
    "polish",
    "polish_at_contacts",
    "pressure_critical_point",
    "q1_spec",
    "replicate",
    "stability",
    "stability_at_contact",
    "stability_at_theta",
    "u_spec",
    "u_stability",
    "verdict",
    "wavenumbers",
]

Contact = Literal["tip", "free"]


# ---------------------------------------------------------------- static structure


@dataclasses.dataclass(frozen=True)
class Gap:
    """Static type of the interface in one gap (between hair n and hair n + 1).

    Attributes:
        a: contact on hair n (its right side): ``"tip"`` (pinned at s = 1) or ``"free"``.
        b: contact on hair n + 1 (its left side): ``"tip"`` or ``"free"``.
        flooded: the gap is wetted down to the substrate (U); ``a`` and ``b`` are then ignored and
            both hair sides in the gap are wet over their whole length.
    """

    a: Contact = "tip"
    b: Contact = "free"
    flooded: bool = False

    def __post_init__(self):
        for name in ("a", "b"):
            if getattr(self, name) not in ("tip", "free"):
                raise ValueError(f"Gap.{name} must be 'tip' or 'free', got {getattr(self, name)!r}")


class HairLayout(NamedTuple):
    """Derived static layout of one hair of a cell: the kind of its left and right contacts
    (``"tip"``, ``"free"`` or ``"flooded"``), the sides of its free contacts (lower first), the
    segments per piece (bottom to top) and the slice ``offset : offset + size`` of its
    variables in the cell vector."""

    left: str
    right: str
    free: tuple
    pieces: tuple
    offset: int
    size: int


@dataclasses.dataclass(frozen=True)
class ChainSpec:
    """Static structure of one periodic cell (hashable: a ``jit`` static argument).

    Attributes:
        gaps: one :class:`Gap` per hair; gap j lies between hair j and hair j + 1 (the last one
            reaches the first hair of the next cell).
        pieces: per hair, the segment counts of its mesh pieces, bottom to top (one piece more
            than the hair has free contacts).
        lower: per hair with two free contacts, which side's contact is lower (``"left"`` or
            ``"right"``); default ``"left"`` (Q1: s0 below L~).
        three_d: 3D mapping (Cassie angle in the energy, anti-Cassie angle in the pinning test).
        pressure: Laplace pressure terms (module docstring, "Laplace pressure"): every interface
            is the arc of radius 1/P on its chord and the energy adds -P x (liquid area);
            ``params.pressure`` is then a traced input (None reads as 0). False compiles none
            of it (the zero-pressure energy, unchanged).
    """

    gaps: tuple
    pieces: tuple
    lower: tuple | None = None
    three_d: bool = False
    pressure: bool = False

    def __post_init__(self):
        object.__setattr__(self, "gaps", tuple(self.gaps))
        object.__setattr__(self, "pieces", tuple(tuple(int(n) for n in p) for p in self.pieces))
        if self.lower is not None:
            object.__setattr__(self, "lower", tuple(self.lower))
        if self.pressure and self.three_d:
            raise ValueError("pressure=True is a 2D model: three_d must be False")
        if len(self.gaps) < 1 or len(self.pieces) != len(self.gaps):
            raise ValueError("need at least one hair, and one gap and one pieces tuple per hair")
        for j, lay in enumerate(self.layouts):
            if len(lay.pieces) != len(lay.free) + 1 or min(lay.pieces) < 1:
                raise ValueError(
                    f"hair {j} has {len(lay.free)} free contact(s) and needs "
                    f"{len(lay.free) + 1} mesh pieces of >= 1 segment, got {lay.pieces}"
                )

    @property
    def n_hairs(self) -> int:
        """Hairs per cell, P."""
        return len(self.gaps)

    @functools.cached_property
    def layouts(self) -> tuple:
        """Per hair, its :class:`HairLayout`."""
        out, offset, p = [], 0, len(self.gaps)
        for j in range(p):
            gl, gr = self.gaps[(j - 1) % p], self.gaps[j]
            left = "flooded" if gl.flooded else gl.b
            right = "flooded" if gr.flooded else gr.a
            free = [side for side, kind in (("left", left), ("right", right)) if kind == "free"]
            if len(free) == 2 and self.lower is not None and self.lower[j] == "right":
                free.reverse()
            size = len(free) + sum(self.pieces[j])
            out.append(HairLayout(left, right, tuple(free), self.pieces[j], offset, size))
            offset += size
        return tuple(out)

    @property
    def n_vars(self) -> int:
        """Variables per cell."""
        return sum(lay.size for lay in self.layouts)

    @property
    def contact_indices(self) -> np.ndarray:
        """Positions of the free contact coordinates in the cell vector (hair by hair)."""
        return np.asarray(
            [lay.offset + i for lay in self.layouts for i in range(len(lay.free))], dtype=int
        )

    @property
    def shape_indices(self) -> np.ndarray:
        """Positions of the scaled curvatures (everything that is not a contact)."""
        return np.setdiff1d(np.arange(self.n_vars), self.contact_indices)


def p1_spec(
    n_lower: int = 16, n_upper: int = 16, *, three_d: bool = False, pressure: bool = False
) -> ChainSpec:
    """Singlet P1: one hair per cell; the interface runs from the tip of hair n to s0 on hair
    n + 1. Cell variables (s0, q_1 .. q_N), N = n_lower + n_upper segments split at s0."""
    return ChainSpec(
        (Gap("tip", "free"),), ((n_lower, n_upper),), three_d=three_d, pressure=pressure
    )


def p2_spec(
    n_lower: int = 16, n_upper: int = 16, *, three_d: bool = False, pressure: bool = False
) -> ChainSpec:
    """Doublet P2: two hairs per cell; gap 0 joins their tips, gap 1 the points s0 of hair 1 and
    of hair 2 (= hair 0 of the next cell). Hair 0 bends toward +x, hair 1 is its mirror image.
    Cell variables (s0_0, q^0, s0_1, q^1)."""
    pieces = ((n_lower, n_upper), (n_lower, n_upper))
    gaps = (Gap("tip", "tip"), Gap("free", "free"))
    return ChainSpec(gaps, pieces, three_d=three_d, pressure=pressure)


def f_spec(n: int = 32, *, pressure: bool = False) -> ChainSpec:
    """Fully suspended F: one hair per cell, the interface pinned at both tips; no free contacts.
    Cell variables (q_1 .. q_n). Under pressure the tips carry the arcs' load and the hairs
    buckle above Euler's w_B (:mod:`jaxhair.laplace`); the Bloch band says at which wavelength
    first. Start from :func:`from_f_solution`."""
    return ChainSpec((Gap("tip", "tip"),), ((n,),), pressure=pressure)


def q1_spec(n_lower: int, n_mid: int, n_upper: int, *, three_d: bool = False) -> ChainSpec:
    """Quasi-suspended singlet Q1: both contacts of the gap free; on each hair the contact from
    the left (b_{n-1} = s0) lies below the one on its right (a_n = L~)."""
    pieces = ((n_lower, n_mid, n_upper),)
    return ChainSpec((Gap("free", "free"),), pieces, ("left",), three_d=three_d)


def u_spec(n: int = 32, *, three_d: bool = False, pressure: bool = False) -> ChainSpec:
    """Unzipped doublet U: gap 0 joins the tips, gap 1 is flooded; no free contacts."""
    gaps = (Gap("tip", "tip"), Gap(flooded=True))
    return ChainSpec(gaps, ((n,), (n,)), three_d=three_d, pressure=pressure)


# ---------------------------------------------------------------- geometry and energy


class HairGeometry(NamedTuple):
    """Discrete shape of one hair, relative to its root: node arc lengths ``s``, angles ``psi``
    and positions ``x``, ``z`` (N + 1 each); ``contact`` = (left, right) contact coordinates
    (1 at a tip, 0 for a flooded side) and ``node`` = their node indices (-1 if flooded)."""

    s: jax.Array
    psi: jax.Array
    x: jax.Array
    z: jax.Array
    contact: tuple
    node: tuple


def _hair(xh, lay: HairLayout, omega) -> HairGeometry:
    nf = len(lay.free)
    c, q = xh[:nf], xh[nf:]
    one = jnp.ones((), xh.dtype)
    bounds = [0.0 * one, *(c[i] for i in range(nf)), one]
    lengths = jnp.stack([bounds[j + 1] - bounds[j] for j in range(nf + 1)])
    reps = np.asarray(lay.pieces)
    n = int(reps.sum())
    h = jnp.repeat(lengths / reps, reps, total_repeat_length=n)
    sqh = jnp.repeat(jnp.sqrt(lengths / reps), reps, total_repeat_length=n)
    zero = jnp.zeros((1,), xh.dtype)
    psi = omega + jnp.concatenate([zero, jnp.cumsum(q * sqh)])
    sm, cm = sincos(0.5 * (psi[1:] + psi[:-1]))
    x = jnp.concatenate([zero, jnp.cumsum(h * sm)])
    z = jnp.concatenate([zero, jnp.cumsum(h * cm)])
    s = jnp.concatenate([zero, jnp.cumsum(h)])
    breaks = np.cumsum(reps)[:-1]
    contact, node = [], []
    for side, kind in (("left", lay.left), ("right", lay.right)):
        if kind == "free":
            i = lay.free.index(side)
            contact.append(c[i])
            node.append(int(breaks[i]))
        elif kind == "tip":
            contact.append(one)
            node.append(n)
        else:
            contact.append(0.0 * one)
            node.append(-1)
    return HairGeometry(s, psi, x, z, tuple(contact), tuple(node))


def _slice(x_cell, lay: HairLayout):
    return x_cell[lay.offset : lay.offset + lay.size]


def geometry(x_cell, spec: ChainSpec, params: HairParams) -> list:
    """Per hair of one cell, its :class:`HairGeometry` (positions relative to its own root)."""
    return [_hair(_slice(x_cell, lay), lay, params.omega) for lay in spec.layouts]


def _chord(g_left: HairGeometry, g_right: HairGeometry):
    """(dx, dz) = r_{n+1}(b_n) - r_n(a_n), so that Lambda_n = (D + dx, dz)."""
    ia, ib = g_left.node[1], g_right.node[0]
    return g_right.x[ib] - g_left.x[ia], g_right.z[ib] - g_left.z[ia]


def _gap_path_z_dx(g_left: HairGeometry, g_right: HairGeometry, D, flooded: bool):
    """int z dx along the lower boundary of a gap's liquid (module docstring): down hair n's
    wetted right side, across (the chord, or the substrate if flooded, where z = 0), up hair
    n + 1's wetted left side; hair n + 1 is shifted by D."""
    ia = 0 if flooded else g_left.node[1]
    ib = 0 if flooded else g_right.node[0]
    down = -pressure.polyline_z_dx(g_left.x[ia:], g_left.z[ia:])
    up = pressure.polyline_z_dx(D + g_right.x[ib:], g_right.z[ib:])
    if flooded:
        return down + up
    across = pressure.chord_z_dx(g_left.x[ia], g_left.z[ia], D + g_right.x[ib], g_right.z[ib])
    return down + across + up


def _cell_energy(x_cell, y_cell, spec: ChainSpec, params: HairParams, wet: bool = True):
    """Energy of one cell: its hairs and gaps, the last gap reaching hair 0 of the next cell
    (variables ``y_cell``). ``wet=False`` leaves out the theta terms (wetting, flooding)."""
    theta, _ = wetting_angles(Scene(three_d=spec.three_d), params)
    cos_t = jnp.cos(theta)
    lays = spec.layouts
    geo = geometry(x_cell, spec, params)
    nxt = _hair(_slice(y_cell, lays[0]), lays[0], params.omega)
    if spec.pressure:
        P = pressure_value(params)
        f_ref = pressure.arc_energy(params.D, P) + P * params.D * jnp.cos(params.omega)
    total = 0.0
    for j, lay in enumerate(lays):
        q = x_cell[lay.offset + len(lay.free) : lay.offset + lay.size]
        total = total + 0.5 * jnp.sum(q * q) / params.w**2
        if wet:
            total = total - cos_t * ((1.0 - geo[j].contact[0]) + (1.0 - geo[j].contact[1]))
        right = geo[j + 1] if j + 1 < len(lays) else nxt
        flooded = spec.gaps[j].flooded
        if flooded and wet:
            total = total - params.D * cos_t  # the wetted substrate
        if spec.pressure:
            path = _gap_path_z_dx(geo[j], right, params.D, flooded)
            arc = 0.0 if flooded else pressure.arc_energy(_chord_length(geo[j], right, params), P)
            total = total + arc + P * path - f_ref
        elif flooded:
            total = total - params.D
        else:
            dx, dz = _chord(geo[j], right)
            lam = jnp.sqrt((params.D + dx) ** 2 + dz**2)
            # |Lambda| - D, free of the cancellation of sqrt(.) - D near the F state
            total = total + (2.0 * params.D * dx + dx * dx + dz * dz) / (lam + params.D)
    return total


def _chord_length(g_left: HairGeometry, g_right: HairGeometry, params: HairParams):
    dx, dz = _chord(g_left, g_right)
    return jnp.sqrt((params.D + dx) ** 2 + dz**2)


def energy(x, spec: ChainSpec, params: HairParams):
    """Energy of a periodic chain of K cells relative to F [gamma L, whole chain]: ``x`` of
    shape ``(K, spec.n_vars)``, or ``(spec.n_vars,)`` for one periodic cell (K = 1)."""
    x = jnp.atleast_2d(x)
    f = jax.vmap(lambda a, b: _cell_energy(a, b, spec, params))
    return jnp.sum(f(x, jnp.roll(x, -1, axis=0)))


def replicate(x_cell, copies: int):
    """Variables ``(copies, n_vars)`` of the uniform chain made of ``copies`` identical cells."""
    return jnp.tile(jnp.asarray(x_cell)[None, :], (copies, 1))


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


# ---------------------------------------------------------------- periodic states


def node_arclengths(s0, pieces):
    """Node arc lengths of a hair cut at contact ``s0`` into ``pieces = (n_lower, n_upper)``
    uniform segments (traceable in s0)."""
    n1, n2 = pieces
    t1 = jnp.arange(n1 + 1) / n1
    t2 = jnp.arange(1, n2 + 1) / n2
    return jnp.concatenate([s0 * t1, s0 + (1.0 - s0) * t2])


def encode_hair(psi, contacts, pieces):
    """Hair variables (contacts, q) from node angles ``psi`` (root first, N + 1) on the mesh cut
    at ``contacts`` (lower first) into ``pieces``; q_i = dpsi_i / sqrt(h_i)."""
    one = jnp.ones_like(psi[0])
    bounds = [0.0 * one, *(jnp.asarray(c) for c in contacts), one]
    reps = np.asarray(pieces)
    lengths = jnp.stack([bounds[j + 1] - bounds[j] for j in range(len(reps))])
    sqh = jnp.repeat(jnp.sqrt(lengths / reps), reps, total_repeat_length=int(reps.sum()))
    q = jnp.diff(psi) / sqh
    if not contacts:
        return q
    return jnp.concatenate([jnp.stack([jnp.asarray(c) for c in contacts]), q])


def _kind(spec: ChainSpec) -> str:
    two = all(len(p) == 2 for p in spec.pieces)
    if spec.gaps == (Gap("tip", "free"),) and two:
        return "P1"
    if spec.gaps == (Gap("tip", "tip"), Gap("free", "free")) and two:
        if spec.pieces[0] != spec.pieces[1]:
            raise ValueError("the doublet's two hairs need the same mesh")
        return "P2"
    raise ValueError("expected a p1_spec or p2_spec cell")


def from_analytic(spec: ChainSpec, params: HairParams, s0):
    """One periodic P1 or P2 cell sampled at the mesh nodes from the exact fixed-s0 shape
    (:func:`jaxhair.analytic.psi_profile`); scalar ``params`` and ``s0`` (vmap for batches).
    P2 uses vertical roots (its mirror symmetry needs omega = 0). Polish the result with
    :func:`polish` (fixed theta) or :func:`polish_at_contacts` (fixed s0)."""
    kind = _kind(spec)
    tilted = kind == "P1"
    omega = params.omega if tilted else 0.0 * params.w
    scene = Scene(kind, tilted=tilted, three_d=False)
    prm = HairParams(params.theta, params.w, params.D, omega)
    pieces = spec.pieces[0]
    psi = analytic.psi_profile(scene, prm, s0, node_arclengths(s0, pieces))
    psi = psi.at[0].set(omega)
    x0 = encode_hair(psi, [s0], pieces)
    return x0 if kind == "P1" else jnp.concatenate([x0, encode_hair(-psi, [s0], pieces)])


def from_f_solution(spec: ChainSpec, params: HairParams):
    """One periodic F cell (:func:`f_spec`) sampled from the exact F hair of
    :func:`jaxhair.laplace.psi_profile` (eq. fullySuspendedLaplace: buckled above w_B, bent
    for Omega != 0) for P > 0, the straight hair at Omega otherwise; scalar ``params``. Polish
    with :func:`polish`."""
    if spec.gaps != (Gap("tip", "tip"),) or len(spec.pieces[0]) != 1:
        raise ValueError("expected an f_spec cell")
    n = spec.pieces[0][0]
    P = pressure_value(params)
    s = jnp.arange(n + 1) / n
    p_safe = jnp.where(P > 0, P, 1.0)
    bent = laplace.psi_profile(s, params.w, p_safe, params.D, params.omega)
    psi = jnp.where(P > 0, bent, 0.0 * s + params.omega)
    return encode_hair(psi.at[0].set(params.omega), [], (n,))


class Polished(NamedTuple):
    """A critical point of the periodic (one-cell) energy.

    Attributes:
        x: cell variables.
        theta: the contact angle of the equilibrium [rad] (the input theta for :func:`polish`;
            the one that makes the fixed contacts an equilibrium for :func:`polish_at_contacts`;
            the Cassie angle in 3D).
        theta_spread: for :func:`polish_at_contacts`, the spread of cos(theta) over the free
            contacts (zero for a uniform state, where all give the same angle); 0 otherwise.
        grad_norm: norm of the gradient in the variables that were solved for.
    """

    x: jax.Array
    theta: jax.Array
    theta_spread: jax.Array
    grad_norm: jax.Array


def polish(x_cell, spec: ChainSpec, params: HairParams, n_iter: int = 8) -> Polished:
    """Newton's method on the periodic (K = 1) energy at fixed theta from ``x_cell`` (e.g.
    :func:`from_analytic`): it converges to the nearby critical point, minimum or saddle. A
    critical point of the cell is one of every chain of copies (translation symmetry). Near a
    fold the discrete equilibrium may not exist at a given theta; use
    :func:`polish_at_contacts` there."""
    fun = lambda v: energy(v, spec, params)  # noqa: E731
    grad, hess = jax.grad(fun), jax.hessian(fun)
    x = jax.lax.fori_loop(0, n_iter, lambda _, v: v - jnp.linalg.solve(hess(v), grad(v)), x_cell)
    theta, _ = wetting_angles(Scene(three_d=spec.three_d), params)
    return Polished(x, theta, jnp.zeros_like(theta), jnp.linalg.norm(grad(x)))


def polish_at_contacts(x_cell, spec: ChainSpec, params: HairParams, n_iter: int = 8) -> Polished:
    """Newton on the shape variables with every free contact held fixed, then the angle that
    makes the contacts an equilibrium: theta enters the energy only through -cos(theta) times
    the wetted length, linear in each contact with slope +cos(theta), so dE/dc_i = 0 gives
    cos(theta) = -dE_rest/dc_i (E_rest: the energy without the theta terms). This parametrises
    the equilibria by their contact point and passes through folds, where theta(s0) turns and
    Newton at fixed theta has no root. ``params.theta`` is ignored. Needs free contacts."""
    idx, cidx = spec.shape_indices, spec.contact_indices
    if cidx.size == 0:
        raise ValueError("polish_at_contacts needs a cell with free contacts")
    fun = lambda v: _cell_energy(v, v, spec, params, wet=False)  # noqa: E731
    grad, hess = jax.grad(fun), jax.hessian(fun)

    def step(_, v):
        return v.at[idx].add(-jnp.linalg.solve(hess(v)[np.ix_(idx, idx)], grad(v)[idx]))

    x = jax.lax.fori_loop(0, n_iter, step, x_cell)
    g = grad(x)
    cos_t = -g[cidx]
    theta = jnp.arccos(jnp.clip(jnp.mean(cos_t), -1.0, 1.0))
    return Polished(x, theta, jnp.max(cos_t) - jnp.min(cos_t), jnp.linalg.norm(g[idx]))


# ---------------------------------------------------------------- Hessians and Bloch spectra


def cell_blocks(x_cell, spec: ChainSpec, params: HairParams):
    """``(A, C, Z)``: the Hessian of the cell energy f(X, Y) at X = Y = ``x_cell``, split into
    d2f/dX2, d2f/dXdY and d2f/dY2 (each n_vars x n_vars)."""
    n = spec.n_vars
    f = lambda v: _cell_energy(v[:n], v[n:], spec, params)  # noqa: E731
    h = jax.hessian(f)(jnp.concatenate([x_cell, x_cell]))
    return h[:n, :n], h[:n, n:], h[n:, n:]


def bloch_hessian(x_cell, spec: ChainSpec, params: HairParams, k):
    """Complex Hermitian H(k) = A + Z + C e^{ik} + C^T e^{-ik} for cell wavenumbers ``k`` (any
    shape; the result has trailing axes (n_vars, n_vars))."""
    a, c, z = cell_blocks(x_cell, spec, params)
    ph = jnp.exp(1j * jnp.asarray(k))[..., None, None]
    return (a + z) + c * ph + c.T * jnp.conj(ph)


def bloch_spectrum(x_cell, spec: ChainSpec, params: HairParams, k):
    """Eigenvalues of H(k), ascending: shape ``k.shape + (n_vars,)``."""
    return jnp.linalg.eigvalsh(bloch_hessian(x_cell, spec, params, k))


def edge_spectra(x_cell, spec: ChainSpec, params: HairParams):
    """Eigenvalues (2, n_vars) of the real blocks H(0) (periodic) and H(pi) (neighbouring
    cells in antiphase), ascending: a cheap real path for the two ends of the Bloch band."""
    a, c, z = cell_blocks(x_cell, spec, params)
    s = c + c.T
    return jnp.linalg.eigvalsh(jnp.stack([a + z + s, a + z - s]))


def chain_hessian(x, spec: ChainSpec, params: HairParams):
    """Dense Hessian of the chain energy at chain variables ``x`` (K, n_vars), flattened cell
    by cell: the brute-force counterpart of the Bloch blocks."""
    shape = jnp.shape(x)
    return jax.hessian(lambda v: energy(v.reshape(shape), spec, params))(jnp.reshape(x, (-1,)))


def wavenumbers(n_k: int = 17):
    """Cell wavenumbers pi j / (n_k - 1), j = 0 .. n_k - 1: k = 0 first, pi last."""
    return jnp.linspace(0.0, math.pi, n_k)


def chain_wavenumbers(copies: int):
    """The K wavenumbers 2 pi j / K whose Bloch spectra make up a chain of K cells, folded into
    [0, pi] by k -> -k (with multiplicity)."""
    k = 2.0 * math.pi * np.arange(copies) / copies
    return jnp.asarray(np.where(k > math.pi, 2.0 * math.pi - k, k))


# ---------------------------------------------------------------- verdicts


class Stability(NamedTuple):
    """Stability of a periodic state against perturbations of every sampled wavelength.

    Attributes:
        lam_min: smallest Hessian eigenvalue over the sampled cell wavenumbers.
        k_min: the wavenumber where it occurs [rad per cell].
        lam_k0: smallest eigenvalue of the k = 0 block (periodicity enforced; for P1 the
            single-hair stability, sign of d theta_eq/d s0).
        lam_k: smallest eigenvalue at each sampled wavenumber.
        pin_margin: smallest Gibbs margin theta_pin - beta of the pinned contacts [rad] (+inf if
            none); > 0: every bound is active with the right multiplier sign.
        contacts_ok: free contacts strictly inside (0, 1), in their static order.
        arcs_clear: every interface stays inside its gap (:func:`gap_arcs_clear`; True without
            pressure).
        floods: some interface arc reaches the substrate (:func:`gap_floods`): that gap floods
            (the sag transition), so the state is not kept.
        grad_norm: gradient norm of the periodic energy at the state (wrt all variables).
        converged: ``grad_norm < tol``.
        periodic_stable: an isolated minimum when periodicity is enforced (k = 0 only).
        stable: a minimum against every sampled wavenumber.
    """

    lam_min: jax.Array
    k_min: jax.Array
    lam_k0: jax.Array
    lam_k: jax.Array
    pin_margin: jax.Array
    contacts_ok: jax.Array
    arcs_clear: jax.Array
    floods: jax.Array
    grad_norm: jax.Array
    converged: jax.Array
    periodic_stable: jax.Array
    stable: jax.Array


def _contacts_ok(x_cell, spec: ChainSpec):
    ok = jnp.ones((), bool)
    for lay in spec.layouts:
        vals = [x_cell[lay.offset + i] for i in range(len(lay.free))]
        for lo, hi in zip([0.0, *vals], [*vals, 1.0], strict=True):
            ok = ok & (hi > lo)
    return ok


def stability(x_cell, spec: ChainSpec, params: HairParams, k=None, *, tol=1e-8) -> Stability:
    """Verdict for the periodic state ``x_cell`` (an equilibrium at ``params``, e.g. from
    :func:`polish`, or from :func:`polish_at_contacts` with theta set to the returned angle).
    ``k``: cell wavenumbers to test, k = 0 first (default :func:`wavenumbers`)."""
    k = wavenumbers() if k is None else jnp.asarray(k)
    lam = bloch_spectrum(x_cell, spec, params, k)[:, 0]
    i = jnp.argmin(lam)
    pin = pinning(x_cell, spec, params)
    pin_margin = jnp.min(jnp.where(jnp.isnan(pin), jnp.inf, pin))
    g = jnp.linalg.norm(jax.grad(lambda v: energy(v, spec, params))(x_cell))
    inside = _contacts_ok(x_cell, spec)
    clear = gap_arcs_clear(x_cell, spec, params)
    floods = jnp.any(gap_floods(x_cell, spec, params))
    ok = inside & clear & ~floods & (g < tol) & (pin_margin > 0)
    return Stability(
        lam_min=lam[i],
        k_min=k[i],
        lam_k0=lam[0],
        lam_k=lam,
        pin_margin=pin_margin,
        contacts_ok=inside,
        arcs_clear=clear,
        floods=floods,
        grad_norm=g,
        converged=g < tol,
        periodic_stable=ok & (lam[0] > 0),
        stable=ok & (lam[i] > 0),
    )


def verdict(st: Stability) -> str:
    """Readable verdict for one (unbatched) :class:`Stability` (host side)."""
    if not bool(st.converged):
        return f"not an equilibrium (|grad| = {float(st.grad_norm):.1e})"
    if not bool(st.contacts_ok):
        return "a free contact left its interval (outside this static spec)"
    if not bool(st.arcs_clear):
        return "an interface arc leaves its gap (through a hair, or from its dry side)"
    if bool(st.floods):
        return "an interface arc reaches the substrate: the gap floods (sag transition)"
    if not float(st.pin_margin) > 0:
        return f"depinned: Gibbs margin {math.degrees(float(st.pin_margin)):+.3f} deg"
    if not float(st.lam_k0) > 0:
        return f"unstable with periodicity enforced (k = 0, lambda = {float(st.lam_k0):+.3e})"
    if not float(st.lam_min) > 0:
        return (
            f"periodic-stable but unstable at k = {float(st.k_min):.4f} rad/cell "
            f"(lambda = {float(st.lam_min):+.3e}, k = 0: {float(st.lam_k0):+.3e})"
        )
    return f"stable at every sampled k (smallest lambda {float(st.lam_min):+.3e})"


# ---------------------------------------------------------------- batched drivers


# The batched fields, in HairParams order (a_over_dy before pressure), rebuilt in that order.
_CHAIN_FIELDS = ("theta", "w", "D", "omega", "a_over_dy")


def _batch(spec: ChainSpec, params: HairParams, *extra):
    """(shape, flat leaves, number of HairParams leaves): params broadcast with ``extra``."""
    if params.pressure is not None and not spec.pressure:  # pytree structure: known outside jit
        raise ValueError(
            "params.pressure is set but the spec has no pressure terms: build it with "
            "pressure=True (e.g. p1_spec(..., pressure=True))"
        )
    names = _CHAIN_FIELDS + (("pressure",) if params.pressure is not None else ())
    fields = [getattr(params, name) for name in names]
    leaves = [jnp.asarray(v, float) for v in (*fields, *extra)]
    shape = jnp.broadcast_shapes(*(v.shape for v in leaves))
    flat = [jnp.broadcast_to(v, shape).reshape(-1) for v in leaves]
    return shape, flat, len(names)


def _unbatch(shape, tree):
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), tree)


@partial(jax.jit, static_argnums=0, static_argnames=("n_iter",))
def stability_at_theta(spec: ChainSpec, params: HairParams, s0, k, n_iter: int = 8):
    """P1/P2 state at the given theta: start from the exact shape at contact ``s0`` (the
    equilibrium's s0, e.g. from :func:`jaxhair.analytic.equilibria`), Newton on the discrete
    energy at fixed theta, then :func:`stability` over cell wavenumbers ``k``. ``params``
    leaves and ``s0`` broadcast together (batch); returns ``(Polished, Stability)``."""
    shape, flat, n_p = _batch(spec, params, s0)

    def one(*v):
        p = HairParams(*v[:n_p])
        pol = polish(from_analytic(spec, p, v[n_p]), spec, p, n_iter)
        return pol, stability(pol.x, spec, p, k)

    return _unbatch(shape, jax.vmap(one)(*flat))


@partial(jax.jit, static_argnums=0, static_argnames=("n_iter",))
def stability_at_contact(spec: ChainSpec, params: HairParams, s0, k, n_iter: int = 8):
    """P1/P2 equilibrium parametrised by its contact point ``s0`` (passes through folds):
    exact shape at s0, Newton on the shape at fixed s0 (:func:`polish_at_contacts`), theta set
    to the resulting equilibrium angle, then :func:`stability` over ``k``. ``params.theta`` is
    ignored; batched like :func:`stability_at_theta`. Returns ``(Polished, Stability)``."""
    shape, flat, n_p = _batch(spec, params, s0)

    def one(*v):
        p = HairParams(*v[:n_p])
        pol = polish_at_contacts(from_analytic(spec, p, v[n_p]), spec, p, n_iter)
        p = dataclasses.replace(p, theta=_young(spec, pol.theta, p))
        return pol, stability(pol.x, spec, p, k)

    return _unbatch(shape, jax.vmap(one)(*flat))


@partial(jax.jit, static_argnums=0, static_argnames=("n_iter",))
def edges_at_contact(spec: ChainSpec, params: HairParams, s0, n_iter: int = 8):
    """Like :func:`stability_at_contact` but only the real k = 0 and k = pi blocks: returns
    ``(theta, lam_0, lam_pi, pin_margin, grad_norm)``, the cheap path for locating band edges
    once a wavenumber scan has shown the extremes sit at the ends of [0, pi]."""
    shape, flat, n_p = _batch(spec, params, s0)

    def one(*v):
        p = HairParams(*v[:n_p])
        pol = polish_at_contacts(from_analytic(spec, p, v[n_p]), spec, p, n_iter)
        p = dataclasses.replace(p, theta=_young(spec, pol.theta, p))
        lam = edge_spectra(pol.x, spec, p)[:, 0]
        pin = pinning(pol.x, spec, p)
        margin = jnp.min(jnp.where(jnp.isnan(pin), jnp.inf, pin))
        return pol.theta, lam[0], lam[1], margin, pol.grad_norm

    return _unbatch(shape, jax.vmap(one)(*flat))


def from_u_start(spec: ChainSpec, params: HairParams):
    """One periodic U cell (:func:`u_spec`) sampled from the exact zero-pressure doublet shape
    at s0 = 0 (:func:`jaxhair.analytic.psi_profile`: hair 0 bends toward hair 1 across the tip
    gap, hair 1 is its mirror image); scalar ``params``, vertical roots. Polish with
    :func:`polish` (under pressure the shape moves)."""
    if spec.gaps != (Gap("tip", "tip"), Gap(flooded=True)) or spec.pieces[0] != spec.pieces[1]:
        raise ValueError("expected a u_spec cell")
    n = spec.pieces[0][0]
    prm = HairParams(params.theta, params.w, params.D, 0.0 * params.w)
    s = jnp.arange(n + 1) / n
    psi = analytic.psi_profile(Scene("P2"), prm, 0.0 * params.w, s).at[0].set(0.0)
    return jnp.concatenate([encode_hair(psi, [], (n,)), encode_hair(-psi, [], (n,))])


_STARTS = {"F": from_f_solution, "U": from_u_start}


@partial(jax.jit, static_argnums=(0, 1), static_argnames=("n_iter",))
def _solved_stability(state: str, spec: ChainSpec, params: HairParams, k, n_iter: int):
    shape, flat, n_p = _batch(spec, params)

    def one(*v):
        p = HairParams(*v[:n_p])
        pol = polish(_STARTS[state](spec, p), spec, p, n_iter)
        return pol, stability(pol.x, spec, p, k)

    return _unbatch(shape, jax.vmap(one)(*flat))


def f_stability(spec: ChainSpec, params: HairParams, k, n_iter: int = 12):
    """The F state of every hair alike (:func:`from_f_solution`, then Newton on the periodic
    energy, :func:`polish`) and its stability over cell wavenumbers ``k`` (k = 0: every hair
    bends alike, the single-hair F of :mod:`jaxhair.laplace`; k = pi: neighbours in antiphase).
    ``params`` leaves broadcast together (batch); returns ``(Polished, Stability)``;
    ``Stability.pin_margin`` is the Gibbs margin of the tips' two faces (< 0: F -> C or P)."""
    return _solved_stability("F", spec, params, k, n_iter=n_iter)


def u_stability(spec: ChainSpec, params: HairParams, k, n_iter: int = 12):
    """The unzipped doublet U (:func:`u_spec`; start :func:`from_u_start`, then Newton) and its
    stability over cell wavenumbers ``k`` (per cell of two hairs), batched like
    :func:`f_stability`. ``Stability.pin_margin`` is the Gibbs margin of the bridging arc at the
    tips (< 0: U -> C, the paper's bridging interface depinning, here with the arc's angle);
    ``floods``: the bridging arc reaches the substrate."""
    return _solved_stability("U", spec, params, k, n_iter=n_iter)


# one program instead of eager dispatch of its root scan (seconds per call on the host)
_psi_tip = jax.jit(laplace.psi_tip)


class CriticalPoint(NamedTuple):
    """The critical point of P1 under a Laplace pressure (:func:`pressure_critical_point`).

    Attributes:
        theta: its Young angle [rad]: where the F tip depins on the face the P1 contact
            reaches (hair n+1's left face) at ``w``, ``pi/2 + beta + psi_tip(w)`` with the
            exact, signed F tip angle (:func:`jaxhair.laplace.psi_tip`), which the discrete
            equilibrium angle at s0 -> 1 approaches. For tilted hairs under pressure the F hair
            is bent (|psi_tip| > |Omega|), so this lies above the paper's
            ``pi/2 + beta + Omega`` (:func:`jaxhair.laplace.critical_theta`) for Omega > 0
            (0.26 deg at P = 0.1, D = 2, Omega = 5 deg) and below it for Omega < 0; the two
            agree for Omega = 0 (below w_B) or P = 0.
        w: its flexibility, extrapolated to s0 -> 1 (NaN if no bracket was found).
        w_eps: the w where the discrete fold sits at s0 = 1 - eps, one per ``eps``.
        theta_eps: the discrete equilibrium angle there [rad].
        eps: the distances 1 - s0 used.
        found: a sign change of the k = 0 eigenvalue was bracketed for every eps.
        pinned: the F tip is also pinned on its other face (hair n's right face, where the
            interface leaves the tip: ``pi/2 + beta - psi_tip <= theta``), as a critical
            point needs (as :func:`jaxhair.boundaries.critical_point`): False for Omega < 0
            (P1-), whose tip leans away from the interface and depins there first.
    """

    theta: float
    w: float
    w_eps: np.ndarray
    theta_eps: np.ndarray
    eps: np.ndarray
    found: bool
    pinned: bool


def pressure_critical_point(
    P,
    D,
    omega=0.0,
    *,
    n_lower: int = 16,
    n_upper: int = 16,
    eps=(4e-3, 2e-3, 1e-3),
    w_range=(0.05, 20.0),
    n_grid: int = 32,
    rounds: int = 7,
    edges=None,
) -> CriticalPoint:
    """Critical point of P1 under pressure P (one point, host level): where the P1 -> F fold
    leaves s0 = 1, the w with d theta_eq/d s0 (s0 -> 1) = 0, where F depins on that face.
    The paper gives only its theta (90 deg + beta + Omega, exact for vertical hairs); its w
    comes from the discrete singlet (:func:`p1_spec` with
    pressure, N = n_lower + n_upper): for each ``eps`` the w where the periodic (k = 0)
    eigenvalue of the equilibrium at s0 = 1 - eps changes sign (multisection on a log grid of
    ``n_grid`` points over ``w_range``, ``rounds`` refinements), then the quadratic
    extrapolation of w(eps) to eps = 0 (1 - s0_fold is linear in w - w_c; three eps by default).
    At P = 0 this reproduces 1/sqrt(D) (eq. criticalPoint) to ~1e-6 (tests/test_chain_pressure.py).
    ``P``, ``D``, ``omega`` [rad] are floats. Each call runs ``rounds + 1`` batched solves of
    ``n_grid x len(eps)`` equilibria (one compiled program per spec and batch size) with
    ``edges`` (default :func:`edges_at_contact`; :func:`jaxhair.stored.pressure_critical_point`
    passes its stored program, which a new process neither traces nor compiles again)."""
    spec = p1_spec(n_lower, n_upper, pressure=True)
    eps = np.asarray(eps, float)
    n_e = eps.size
    lo = np.full(n_e, w_range[0])
    hi = np.full(n_e, w_range[1])
    found = np.ones(n_e, bool)
    theta_eps = np.full(n_e, np.nan)
    t = np.linspace(0.0, 1.0, n_grid)
    for r in range(rounds + 1):
        if r == 0:  # log grid first: the bracket may span decades
            w = np.exp(np.log(lo)[:, None] + np.log(hi / lo)[:, None] * t)
        else:
            w = lo[:, None] + (hi - lo)[:, None] * t
        s0 = np.broadcast_to(1.0 - eps[:, None], w.shape)
        prm = HairParams(
            jnp.full(w.size, 0.5 * math.pi),
            jnp.asarray(w.ravel()),
            jnp.full(w.size, float(D)),
            jnp.full(w.size, float(omega)),
            jnp.zeros(w.size),
            jnp.full(w.size, float(P)),
        )
        theta, lam0, _, _, _ = (edges or edges_at_contact)(spec, prm, jnp.asarray(s0.ravel()))
        lam0 = np.asarray(lam0).reshape(w.shape)
        theta = np.asarray(theta).reshape(w.shape)
        neg = lam0 < 0
        i = np.argmax(neg, axis=1)
        ok = neg[np.arange(n_e), i] & (i > 0) & ~neg[np.arange(n_e), np.maximum(i - 1, 0)]
        found &= ok
        i = np.maximum(i, 1)
        lo, hi = w[np.arange(n_e), i - 1], w[np.arange(n_e), i]
        theta_eps = theta[np.arange(n_e), i]
    w_eps = 0.5 * (lo + hi)
    if n_e >= 3 and np.allclose(eps[:3], eps[0] / np.array([1.0, 2.0, 4.0])):
        w_c = (8.0 * w_eps[2] - 6.0 * w_eps[1] + w_eps[0]) / 3.0  # quadratic in eps, eps_0 = 4e
    elif n_e >= 2:
        w_c = w_eps[-1] - eps[-1] * (w_eps[-1] - w_eps[-2]) / (eps[-1] - eps[-2])
    else:
        w_c = w_eps[-1]
    ok = bool(found.all())
    w_c = float(w_c) if ok else math.nan
    # the P1 contact reaches the tip on hair n+1's left face: Gibbs angle pi/2 + beta + psi_tip
    # with psi_tip signed (laplace.depinning_theta takes |psi_tip|: the face leaned away from)
    psi_c = float(_psi_tip(w_c, float(P), float(D), float(omega)))
    beta = float(laplace.beta(float(P), float(D)))
    theta_c = 0.5 * math.pi + beta + psi_c
    # Gibbs on the other face (the interface leaves hair n's tip there): marginal for Omega = 0
    pinned = ok and 0.5 * math.pi + beta - psi_c <= theta_c + 1e-9
    return CriticalPoint(theta_c, w_c, w_eps, theta_eps, eps, ok, pinned)


def _young(spec: ChainSpec, theta_shape, params):
    """Young angle whose shape angle is ``theta_shape`` (itself in 2D, Cassie inverse in 3D)."""
    if not spec.three_d:
        return theta_shape
    # unclamped on purpose: a shape angle below the reachable Cassie range has no Young angle
    # (NaN), and a stability verdict there would be meaningless
    return young_from_cassie(theta_shape, params.a_over_dy)


def periodic_stability(state: str, params: HairParams, *, n_lower=16, n_upper=16, k=None):
    """Stability against all wavelengths of the stable periodic P1 (``state="P1"``) or P2
    (``"P2"``) equilibrium at the given parameters (batched, 2D). The equilibrium s0 comes from
    :func:`jaxhair.analytic.equilibria` (its stable root; NaN and ``stable=False`` where there is
    none), then :func:`stability_at_theta`. Returns ``(s0, Polished, Stability)``."""
    if state not in ("P1", "P2"):
        raise ValueError(f"state must be 'P1' or 'P2', got {state!r}")
    spec = p1_spec(n_lower, n_upper) if state == "P1" else p2_spec(n_lower, n_upper)
    eq = analytic.equilibria(Scene(state, tilted=state == "P1"), params)
    stable = np.asarray(eq.stable)
    s0 = np.where(stable, np.asarray(eq.s0), np.nan)
    s0 = np.where(stable.any(-1), np.nanmax(np.where(stable, s0, -np.inf), axis=-1), np.nan)
    k = wavenumbers() if k is None else k
    pol, st = stability_at_theta(spec, params, jnp.asarray(s0), k)
    return s0, pol, st


# Public names for jaxhair.chain_newton, which differentiates the cell energy pair by pair and
# keeps its Newton steps inside the contacts' intervals.
cell_energy = _cell_energy
contacts_ok = _contacts_ok
