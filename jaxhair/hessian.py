"""The exact Hessian of the discrete hair energy through its structure, and O(N) solves with it.

The energy of :mod:`jaxhair.discrete` (scenes without Laplace pressure) is

    E(zeta, q) = |q|^2 / (2 w^2) - cos(zeta)^2 cos(theta) + G(c),   c = r(1) - r(s0),

with node angles psi = Omega + L S(zeta) q (L the lower-triangular matrix of ones: a cumulative
sum; S = diag(sqrt(h)), h the segment lengths, which depend on zeta alone) and the chord ``c``
a sum of segment-local terms of the upper node angles. At fixed zeta, psi is linear in q, so

    H_qq = I / w^2 + M^T (B + U C U^T) M,        M = L S,

exactly, where ``B`` = sum_k (dG/dc_k) d^2 c_k / dpsi^2 is tridiagonal in the node angles (the
rules of :mod:`jaxhair.discrete` couple only the two nodes of a segment; diagonal for the
trapezoid rule), ``U = (dc/dpsi)^T`` has two columns (one in P2) and ``C = d^2 G/dc^2`` is 2 x 2.
zeta couples to everything: its row of the Hessian is one Hessian-vector product of the energy.
Nothing of size N x N is formed.

Solving (H + mu I) p = r (the Newton step of :mod:`jaxhair.newton`, in its scaled variables)
costs O(N): with u = M x, the q-block ``alpha I + M^T B M`` (alpha = 1/w^2 + mu) becomes

    (alpha T0 + diag(h) B + (h1 - h2) e_j (B t)^T) u = L^{-T} S r,      x = (r - M^T B u) / alpha,

T0 = L^{-T} L^{-1} the tridiagonal (2, -1) matrix, e_j the last lower segment, t the indicator of
the upper segments (L^{-T} S^2 L^T = diag(h) plus that one rank-one term, because h takes only
two values). The rank-one term and the rank-two ``U C U^T`` enter by the Woodbury identity
(written without C^{-1}, which P1's interface Hessian lacks: it is singular along the chord),
zeta by its Schur complement: one banded LAPACK solve (``gtsv``, partial pivoting) with five
right-hand sides. S is never inverted, so the ends s0 = 0 and 1 (a segment group of zero
length) are regular.

Laplace pressure adds polygon areas whose Hessian in the node angles is dense (semiseparable):
:func:`supported` is False there and :mod:`jaxhair.newton` refuses such scenes by name.

Units: energies in gamma L per hair (gamma Dy L in 3D); the Hessian in those units per unit of
the variables ``y = (zeta, q)`` of :mod:`jaxhair.discrete` (zeta in rad, q in rad / sqrt(L)).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import discrete
from jaxhair.params import HairParams, Scene

__all__ = [
    "StructuredHessian",
    "dense",
    "matvec",
    "solve_shifted",
    "structured_hessian",
    "supported",
    "value_grad_hessian",
]


class StructuredHessian(NamedTuple):
    """The exact Hessian of :func:`jaxhair.discrete.energy` at one point, in pieces (leaves may
    carry a leading batch axis). Indices 0..N-1 below are the node angles psi_1..psi_N and the
    curvatures q_1..q_N; node 0 (the root, psi = Omega) is fixed.

    Attributes:
        inv_w2: 1/w^2, the bending block (times the identity in q).
        sqrt_h: S, the signed square roots of the segment lengths (N,): sin(zeta)/sqrt(n1)
            below s0, cos(zeta)/sqrt(n2) above [sqrt(L)].
        band_diag, band_off: the tridiagonal B (diagonal (N,), first off-diagonal (N-1,)).
        u: U, dc/dpsi (N, 2) (zero below s0).
        c: C, d^2 G/dc^2 (2, 2).
        border: d^2 E/(dzeta dy), the Hessian's first column (N + 1,).
    """

    inv_w2: jax.Array
    sqrt_h: jax.Array
    band_diag: jax.Array
    band_off: jax.Array
    u: jax.Array
    c: jax.Array
    border: jax.Array


def supported(scene: Scene) -> bool:
    """Whether the structured Hessian covers ``scene`` (every scene without Laplace pressure)."""
    return not scene.pressure


def _check(scene: Scene):
    if not supported(scene):
        raise ValueError(
            "scene.pressure = True is not allowed for the structured Hessian; allowed values "
            "are False (the polygon areas of the pressure energy have a dense Hessian in the "
            "node angles: use jaxhair.minimise)"
        )


def _chord(scene: Scene, params: HairParams, mesh: discrete.Mesh, psi_up, h2):
    """(dx, dz) = r(1) - r(s0) from the upper node angles at a fixed segment length ``h2``."""
    sx, sz = discrete.segment_sums(psi_up, jnp.diff(psi_up), mesh.rule)
    return jnp.stack([h2 * sx, h2 * sz])


def _interface(scene: Scene, params: HairParams, c):
    return discrete.interface_excess(c[0], c[1], scene, params)


def _pieces(scene: Scene, params: HairParams, mesh: discrete.Mesh, y, border):
    """The structured pieces at ``y`` given the Hessian's first column ``border``."""
    n1, N = mesh.n_lower, mesh.n_segments
    psi = discrete.node_angles(scene, params, mesh, y)
    _, _, _, h2 = discrete.increments(mesh, y)
    psi_up = psi[n1:]
    chord = lambda p: _chord(scene, params, mesh, p, h2)  # noqa: E731
    c = chord(psi_up)
    g_c = jax.grad(lambda v: _interface(scene, params, v))(c)
    c_cc = jax.hessian(lambda v: _interface(scene, params, v))(c)
    jac = jax.jacrev(chord)(psi_up)  # (2, n2 + 1)
    # B = d^2 (g_c . c)/dpsi^2 is tridiagonal: three probes, one per node index mod 3
    lam = lambda p: jnp.dot(g_c, chord(p))  # noqa: E731
    gl = jax.grad(lam)
    m = psi_up.shape[0]
    idx = jnp.arange(m)
    probes = (idx[None, :] % 3 == jnp.arange(3)[:, None]).astype(y.dtype)
    cols = jax.vmap(lambda t: jax.jvp(gl, (psi_up,), (t,))[1])(probes)  # (3, m)
    mine = idx % 3
    diag_up = cols[mine, idx]
    off_up = cols[(mine[:-1] + 1) % 3, idx[:-1]]  # B[i, i+1]: probe of node i+1, row i
    zeros = jnp.zeros((n1 - 1,), y.dtype)
    band_diag = jnp.concatenate([zeros, diag_up])  # node n1 is index n1 - 1
    band_off = jnp.concatenate([zeros, off_up])
    u = jnp.concatenate([jnp.zeros((n1 - 1, 2), y.dtype), jac.T], axis=0)
    # S is signed: the increments are q sin(zeta)/sqrt(n1) and q cos(zeta)/sqrt(n2), and zeta
    # may leave [0, pi/2] (s0 = sin(zeta)^2 stays in [0, 1])
    sz, cz = discrete.sincos(y[0])
    sqrt_h = jnp.concatenate(
        [
            jnp.full((n1,), sz / math.sqrt(n1), y.dtype),
            jnp.full((N - n1,), cz / math.sqrt(N - n1), y.dtype),
        ]
    )
    return StructuredHessian(
        inv_w2=1.0 / params.w**2,
        sqrt_h=sqrt_h,
        band_diag=band_diag,
        band_off=band_off,
        u=u,
        c=c_cc,
        border=border,
    )


def value_grad_hessian(scene: Scene, params: HairParams, mesh: discrete.Mesh, y):
    """(energy, dE/dy, :class:`StructuredHessian`) at one point: one forward-over-reverse pass
    for the energy, its gradient and the Hessian's zeta column, plus the chord's derivatives."""
    _check(scene)
    e0 = jnp.zeros_like(y).at[0].set(1.0)
    vg = jax.value_and_grad(lambda v: discrete.energy(scene, params, mesh, v))
    (f, g), (_, hv) = jax.jvp(vg, (y,), (e0,))
    return f, g, _pieces(scene, params, mesh, y, hv)


def structured_hessian(scene: Scene, params: HairParams, mesh: discrete.Mesh, y):
    """The :class:`StructuredHessian` of :func:`jaxhair.discrete.energy` at ``y`` (one point)."""
    return value_grad_hessian(scene, params, mesh, y)[2]


def _tri_apply(d, off, v):
    """B v for the symmetric tridiagonal (d, off) and v (N,) or (N, k)."""
    if v.ndim == 1:
        v = v[:, None]
        return _tri_apply(d, off, v)[:, 0]
    out = d[:, None] * v
    out = out.at[:-1].add(off[:, None] * v[1:])
    return out.at[1:].add(off[:, None] * v[:-1])


def _m(H, v):
    """M v = L S v (cumulative sum)."""
    return jnp.cumsum(H.sqrt_h.reshape((-1,) + (1,) * (v.ndim - 1)) * v, axis=0)


def _mt(H, v):
    """M^T v = S L^T v (reverse cumulative sum)."""
    rc = jnp.flip(jnp.cumsum(jnp.flip(v, 0), axis=0), 0)
    return H.sqrt_h.reshape((-1,) + (1,) * (v.ndim - 1)) * rc


def _qq_apply(H, v, alpha):
    """(alpha I + M^T (B + U C U^T) M) v."""
    mv = _m(H, v)
    inner = _tri_apply(H.band_diag, H.band_off, mv) + H.u @ (H.c @ (H.u.T @ mv))
    return alpha * v + _mt(H, inner)


def matvec(H: StructuredHessian, v):
    """H v for one point (v of length N + 1, the variables y of :mod:`jaxhair.discrete`)."""
    b = H.border
    q = _qq_apply(H, v[1:], H.inv_w2) + b[1:] * v[0]
    return jnp.concatenate([jnp.dot(b, v)[None], q])


def dense(H: StructuredHessian):
    """The (N + 1) x (N + 1) matrix (tests and small N only)."""
    n = H.border.shape[0]
    return jax.vmap(lambda e: matvec(H, e), out_axes=1)(jnp.eye(n, dtype=H.border.dtype))


def _solve_a(H, R, alpha, n1):
    """X = (alpha I + M^T B M)^{-1} R for R (N, k): one tridiagonal solve (module docstring)."""
    N = R.shape[0]
    dt = R.dtype
    h = H.sqrt_h**2
    t0_diag = jnp.full((N,), 2.0, dt).at[-1].set(1.0)
    d = alpha * t0_diag + h * H.band_diag
    du = -alpha + h[:-1] * H.band_off  # row i, column i + 1
    dl = -alpha + h[1:] * H.band_off  # row i + 1, column i
    # L^{-T} S R: (S R)_i - (S R)_{i+1}
    sr = H.sqrt_h[:, None] * R
    rhs = sr - jnp.concatenate([sr[1:], jnp.zeros((1, R.shape[1]), dt)], 0)
    j = n1 - 1  # the last lower segment: the rank-one junction term's row
    ej = jnp.zeros((N, 1), dt).at[j, 0].set(1.0)
    t = (jnp.arange(N) >= n1).astype(dt)
    v = (h[j] - h[n1]) * _tri_apply(H.band_diag, H.band_off, t)
    dl_ = jnp.concatenate([jnp.zeros((1,), dt), dl])
    du_ = jnp.concatenate([du, jnp.zeros((1,), dt)])
    sol = jax.lax.linalg.tridiagonal_solve(dl_, d, du_, jnp.concatenate([rhs, ej], 1))
    z, ze = sol[:, :-1], sol[:, -1]
    u = z - ze[:, None] * (v @ z) / (1.0 + v @ ze)
    bu = _tri_apply(H.band_diag, H.band_off, u)
    return (R - _mt(H, bu)) / alpha


def solve_shifted(H: StructuredHessian, r, mu, n_lower: int, zeta_scale=1.0):
    """p solving (D H D + mu I) p = r for one point, D = diag(1/zeta_scale, 1, ..., 1).

    The Newton step of :mod:`jaxhair.newton` in its scaled variables (zeta_scale = w). Returns
    ``(p, schur)``: ``schur`` is zeta's Schur complement (its sign tells whether the shifted
    matrix is positive definite once the q-block is)."""
    dt = r.dtype
    alpha = H.inv_w2 + mu
    b = H.border[1:] / zeta_scale
    a = H.border[0] / zeta_scale**2 + mu
    V = _mt(H, H.u)  # (N, 2)
    X = _solve_a(H, jnp.stack([r[1:], b, V[:, 0], V[:, 1]], 1), alpha, n_lower)
    ar, ab, av = X[:, 0], X[:, 1], X[:, 2:]
    # (A + V C V^T)^{-1} = A^{-1} - A^{-1} V (I + C V^T A^{-1} V)^{-1} C V^T A^{-1}
    small = jnp.eye(2, dtype=dt) + H.c @ (V.T @ av)

    def woodbury(x):
        return x - av @ jnp.linalg.solve(small, H.c @ (V.T @ x))

    qr, qb = woodbury(ar), woodbury(ab)
    schur = a - jnp.dot(b, qb)
    p0 = (r[0] - jnp.dot(b, qr)) / schur
    pq = qr - qb * p0
    return jnp.concatenate([p0[None], pq]), schur
