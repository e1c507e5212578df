"""Newton minimisation of a chain of K cells (:mod:`jaxhair.chain`) with block-structured
Hessians: iterations that do not grow with the number of hairs, cost linear in it.

The chain energy is sum_c f(X_c, X_{c+1}) (periodic, :func:`jaxhair.chain.energy`), so its
Hessian is block tridiagonal with corners (the periodic wrap): diagonal blocks
D_c = A_c + Z_{c-1} and couplings C_c between cells c and c+1, where [[A_c, C_c], [C_c^T, Z_c]]
is the Hessian of f at (X_c, X_{c+1}) (one ``jax.hessian`` of the cell energy per cell,
vmapped; never the dense (K n) x (K n) matrix).

Solves with H + mu I (:func:`solve_periodic`) eliminate cells 1 .. K-1 by block Thomas (a
``scan`` over cells, O(K n^3)) with cell 0 as the border that closes the ring, then cell 0 by
its Schur complement. The same elimination counts the negative eigenvalues exactly (Sylvester's
law of inertia: the chain Hessian is congruent to the block diagonal of the Schur complements),
so every result carries the second-order verdict of the whole chain at no extra cost.

Globalisation as :mod:`jaxhair.newton`: a Levenberg-Marquardt shift mu with Nielsen's rule,
steps taken only where H + mu I is positive definite (mu raised and the step solved again
otherwise), capped at ``max_step`` per cell and kept inside the contacts' intervals (0 < c_lower <
c_upper < 1 on every hair: :mod:`jaxhair.chain`'s limits), accepted on the ratio of actual to
predicted decrease.

Units as :mod:`jaxhair.chain` (energies in gamma L for the whole chain).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import chain
from jaxhair.chain import ChainSpec
from jaxhair.params import HairParams
from jaxhair.results import RESULTS

__all__ = [
    "ChainMinimum",
    "chain_blocks",
    "chain_matvec",
    "minimise_chain",
    "solve_periodic",
]


class ChainMinimum(NamedTuple):
    """Result of :func:`minimise_chain` (one chain; vmap for batches).

    Attributes:
        x: cell variables (K, n_vars).
        energy: chain energy relative to F [gamma L, whole chain].
        grad_norm: Euclidean norm of dE/dx.
        iterations: accepted Newton steps.
        evaluations: energy-gradient-Hessian evaluations.
        n_negative: negative eigenvalues of the chain Hessian at ``x`` (exact count, block
            elimination); 0 at a strict local minimum.
        converged: grad_norm <= gtol, no failure, and n_negative == 0.
        failure: result code (``RESULTS``): 0, ``max_iter``, ``trust_region``, ``nonfinite`` or
            ``not_minimum`` (stationary with a negative eigenvalue).
    """

    x: jax.Array
    energy: jax.Array
    grad_norm: jax.Array
    iterations: jax.Array
    evaluations: jax.Array
    n_negative: jax.Array
    converged: jax.Array
    failure: jax.Array


def chain_blocks(x, spec: ChainSpec, params: HairParams):
    """``(D, C)``: diagonal blocks D_c (K, n, n) and couplings C_c = d2E/dX_c dX_{c+1} (K, n, n)
    of the chain Hessian at ``x`` (K, n_vars); C_{K-1} couples the last cell to the first."""
    n = spec.n_vars

    def pair(a, b):
        f = lambda v: chain.cell_energy(v[:n], v[n:], spec, params)  # noqa: E731
        return jax.hessian(f)(jnp.concatenate([a, b]))

    h = jax.vmap(pair)(x, jnp.roll(x, -1, axis=0))
    A, C, Z = h[:, :n, :n], h[:, :n, n:], h[:, n:, n:]
    return A + jnp.roll(Z, 1, axis=0), C


def chain_matvec(D, C, v):
    """H v for the block structure ``(D, C)`` and v (K, n)."""
    out = jnp.einsum("kij,kj->ki", D, v) + jnp.einsum("kij,kj->ki", C, jnp.roll(v, -1, 0))
    # block (c, c-1) is C_{c-1}^T
    return out + jnp.einsum("kji,kj->ki", jnp.roll(C, 1, 0), jnp.roll(v, 1, 0))


def _neg(S):
    return jnp.sum(jnp.linalg.eigvalsh(S) < 0, axis=-1)


def solve_periodic(D, C, r, mu):
    """``(p, n_negative, min_pivot)``: p solves (H + mu I) p = r for the chain Hessian of blocks
    ``(D, C)`` and r (K, n); n_negative is the number of negative eigenvalues of H + mu I and
    min_pivot the smallest eigenvalue of any Schur complement (negative where indefinite)."""
    K, n = r.shape
    eye = jnp.eye(n, dtype=r.dtype)
    Dm = D + mu * eye
    if K == 1:
        H = Dm[0] + C[0] + C[0].T
        lam = jnp.linalg.eigvalsh(H)
        return jnp.linalg.solve(H, r[0])[None], jnp.sum(lam < 0), lam[0]
    # cells 1 .. K-1 (T) with the border cell 0: B = H[T, 0], rows 1 and K-1
    B = jnp.zeros((K - 1, n, n), r.dtype)
    B = B.at[0].add(C[0].T).at[K - 2].add(C[K - 1])
    R = jnp.concatenate([r[1:, :, None], B], axis=2)  # (K-1, n, 1 + n)
    off = jnp.concatenate([C[1 : K - 1], jnp.zeros((1, n, n), r.dtype)])  # T[i, i+1], i >= 1

    def forward(carry, xs):
        w_prev_c, w_prev_r = carry  # S_{i-1}^{-1} C_{i-1}, S_{i-1}^{-1} R'_{i-1}
        d, c_prev, c_i, rhs = xs
        S = d - c_prev.T @ w_prev_c
        rp = rhs - c_prev.T @ w_prev_r
        w = jnp.linalg.solve(S, jnp.concatenate([c_i, rp], axis=1))
        lam = jnp.linalg.eigvalsh(S)
        return (w[:, :n], w[:, n:]), (w[:, :n], w[:, n:], jnp.sum(lam < 0), lam[0])

    c_prev = jnp.concatenate([jnp.zeros((1, n, n), r.dtype), C[1 : K - 1]])
    init = (jnp.zeros((n, n), r.dtype), jnp.zeros((n, 1 + n), r.dtype))
    _, (wc, wr, negs, mins) = jax.lax.scan(forward, init, (Dm[1:], c_prev, off, R))

    def backward(x_next, xs):
        wc_i, wr_i = xs
        x = wr_i - wc_i @ x_next
        return x, x

    _, X = jax.lax.scan(backward, jnp.zeros((n, 1 + n), r.dtype), (wc, wr), reverse=True)
    xr, xb = X[:, :, 0], X[:, :, 1:]  # T^{-1} r_T, T^{-1} B
    bt_xb = jnp.einsum("kji,kjl->il", B, xb)
    bt_xr = jnp.einsum("kji,kj->i", B, xr)
    S0 = Dm[0] - bt_xb
    lam0 = jnp.linalg.eigvalsh(S0)
    p0 = jnp.linalg.solve(S0, r[0] - bt_xr)
    pt = xr - jnp.einsum("kil,l->ki", xb, p0)
    n_neg = jnp.sum(negs) + jnp.sum(lam0 < 0)
    return jnp.concatenate([p0[None], pt]), n_neg, jnp.minimum(jnp.min(mins), lam0[0])


def _feasible(x, spec):
    return jnp.all(jax.vmap(lambda xc: chain.contacts_ok(xc, spec))(x))


def minimise_chain(
    x0,
    spec: ChainSpec,
    params: HairParams,
    *,
    gtol: float = 1e-9,
    max_iter: int = 100,
    max_step: float = 1.0,
    eta: float = 1e-4,
    min_shift: float = 1e-5,
    max_shift: float = 1e10,
    max_resolves: int = 6,
    f_noise: float = 1e-12,
) -> ChainMinimum:
    """Minimise the chain energy from ``x0`` (K, n_vars) by Newton steps with the block
    Hessian (module docstring). Pure and jittable (the keyword options are static Python
    numbers; vmap over ``x0`` and ``params`` for batches of chains). ``params`` scalars."""
    x0 = jnp.atleast_2d(x0)
    fun = lambda v: chain.energy(v, spec, params)  # noqa: E731
    vg = jax.value_and_grad(fun)

    def evaluate(x):
        f, g = vg(x)
        D, C = chain_blocks(x, spec, params)
        return f, g, D, C

    def direction(g, D, C, mu):
        def attempt(m):
            p, n_neg, lam_min = solve_periodic(D, C, -g, m)
            # the cap is per cell (the largest cell step), so that it does not tighten as the
            # chain grows: a step of the same size on every cell is one step at any K
            norm = jnp.max(jnp.sqrt(jnp.sum(p * p, axis=1)))
            p = p * jnp.minimum(1.0, max_step / jnp.maximum(norm, 1e-300))
            pred = -(jnp.sum(g * p) + 0.5 * jnp.sum(p * chain_matvec(D, C, p)))
            ok = (n_neg == 0) & (pred > 0) & jnp.isfinite(pred)
            return p, pred, ok, lam_min

        def cond(c):
            return ~c[2] & (c[5] < max_resolves) & (c[4] <= max_shift)

        def body(c):
            _, _, _, lam_min, m, i = c
            m = jnp.maximum(8.0 * m, m + 1.1 * jnp.abs(jnp.minimum(lam_min, 0.0)) + min_shift)
            p, pred, ok, lam_min = attempt(m)
            return p, pred, ok, lam_min, m, i + 1

        p, pred, ok, lam_min = attempt(mu)
        p, pred, ok, _, mu, _ = jax.lax.while_loop(
            cond, body, (p, pred, ok, lam_min, mu, jnp.int32(0))
        )
        return jnp.where(ok, p, 0.0), jnp.where(ok, pred, -1.0), mu

    f0, g0, D0, C0 = evaluate(x0)
    p0, pred0, mu0 = direction(g0, D0, C0, jnp.zeros((), x0.dtype))
    zero = jnp.zeros((), jnp.int32)
    state0 = (x0, f0, g0, D0, C0, p0, pred0, mu0, mu0, jnp.asarray(2.0, x0.dtype), zero, 1)
    state0 = state0 + (~jnp.isfinite(f0) | (jnp.sqrt(jnp.sum(g0 * g0)) <= gtol), zero)

    def cond(s):
        return ~s[12]

    def body(s):
        x, f, g, D, C, p, pred, mu, mu_kept, nu, k, nfev, _, code = s
        xt = x + p
        ft, gt, Dt, Ct = evaluate(xt)
        feasible = _feasible(xt, spec) & jnp.isfinite(ft) & jnp.all(jnp.isfinite(gt))
        actual = f - ft
        good = (pred > 0) & (actual >= eta * pred)
        flat = (
            (pred > 0)
            & (ft <= f + f_noise * (1 + jnp.abs(f)))
            & (jnp.sum(gt * gt) < jnp.sum(g * g))
        )
        accept = feasible & (good | flat)
        rho = actual / jnp.where(pred > 0, pred, 1.0)
        factor = jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * jnp.clip(rho, 0.0, 1.0) - 1.0) ** 3)
        mu_acc = jnp.where(good, mu_kept * factor, mu_kept)
        mu_acc = jnp.where(mu_acc < min_shift, 0.0, mu_acc)
        mu_rej = jnp.maximum(nu * mu_kept, 100.0 * min_shift)
        mu_next = jnp.where(accept, mu_acc, mu_rej)
        nu = jnp.where(accept, 2.0, 2.0 * nu)
        x, f, g, D, C = jax.tree.map(
            lambda a, b: jnp.where(accept, a, b), (xt, ft, gt, Dt, Ct), (x, f, g, D, C)
        )
        mu_try = jnp.where(accept & (rho > 0.25), 0.0, mu_next)
        p, pred, mu_used = direction(g, D, C, mu_try)
        k = k + accept
        conv = jnp.sqrt(jnp.sum(g * g)) <= gtol
        budget = ~conv & ((k >= max_iter) | (nfev + 1 >= 2 * max_iter))
        gave_up = ~conv & (jnp.maximum(mu_next, mu_used) > max_shift)
        code = jnp.where(budget, RESULTS.max_iter, jnp.where(gave_up, RESULTS.trust_region, code))
        done = conv | budget | gave_up
        return (
            x,
            f,
            g,
            D,
            C,
            p,
            pred,
            mu_used,
            jnp.maximum(mu_next, mu_used),
            nu,
            k,
            nfev + 1,
            done,
            code.astype(jnp.int32),
        )

    s = jax.lax.while_loop(cond, body, state0)
    x, f, g, D, C = s[:5]
    code = jnp.where(~jnp.isfinite(f), RESULTS.nonfinite, s[13])
    _, n_neg, _ = solve_periodic(D, C, jnp.zeros_like(g), 0.0)
    gn = jnp.sqrt(jnp.sum(g * g))
    code = jnp.where((code == 0) & (gn <= gtol) & (n_neg > 0), RESULTS.not_minimum, code)
    return ChainMinimum(
        x=x,
        energy=f,
        grad_norm=gn,
        iterations=s[10],
        evaluations=jnp.asarray(s[11], jnp.int32),
        n_negative=n_neg.astype(jnp.int32),
        converged=(code == 0) & (gn <= gtol),
        failure=code.astype(jnp.int32),
    )
