"""Static structure of one periodic cell of the chain (:class:`ChainSpec`, :class:`Gap`, the
cell constructors), its geometry and its energy, with or without Laplace pressure (the model:
:mod:`jaxhair.chain`)."""

from __future__ import annotations

import dataclasses
import functools
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import pressure
from jaxhair.discrete import sincos
from jaxhair.params import HairParams, Scene, pressure_value, wetting_angles

__all__ = [
    "cell_energy",
    "ChainSpec",
    "Contact",
    "Gap",
    "HairGeometry",
    "HairLayout",
    "energy",
    "f_spec",
    "geometry",
    "replicate",
    "p1_spec",
    "p2_spec",
    "q1_spec",
    "u_spec",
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


# The public name of the cell energy, for jaxhair.chain_newton, which differentiates the cell
# energy pair by pair.
cell_energy = _cell_energy
