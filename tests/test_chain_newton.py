"""Block-structured Newton on chains (jaxhair.chain_newton) against the dense chain Hessian
(jax.hessian of the whole chain, jaxhair.chain.chain_hessian) and the one-cell polish."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import chain
from jaxhair import chain_newton as cn
from jaxhair.params import HairParams
from jaxhair.results import RESULTS

DEG = math.pi / 180.0


def _params(theta_deg=100.0, w=1.2):
    return HairParams(*(jnp.float64(v) for v in (theta_deg * DEG, w, 2.0, 0.0, 0.0)))


def _cell(spec, s0, w=1.2):
    p = _params(w=w)
    pol = chain.polish_at_contacts(chain.from_analytic(spec, p, s0), spec, p)
    return dataclasses.replace(p, theta=pol.theta), pol.x


@pytest.mark.parametrize("kind", ["P1", "P2"])
def test_blocks_solve_and_inertia_equal_the_dense_chain_hessian(kind):
    """K = 1, 2, 3 cells (K = 1 and 2: the periodic wrap meets the neighbour coupling): the
    block matvec equals the dense Hessian to rounding (tolerance 1e-12), the shifted solve a
    dense solve (1e-10 relative), and the negative-eigenvalue count the dense spectrum's; the
    P2 state here (s0 = 0.7, unstable with periodicity enforced) has negative eigenvalues, so
    both verdicts occur."""
    spec = chain.p1_spec(3, 4) if kind == "P1" else chain.p2_spec(2, 3)
    p, xc = _cell(spec, 0.6 if kind == "P1" else 0.7)
    n = spec.n_vars
    rng = np.random.default_rng(0)

    @jax.jit
    def both(x, r):
        D, C = cn.chain_blocks(x, spec, p)
        K = x.shape[0]
        Hs = jax.vmap(lambda e: cn.chain_matvec(D, C, e.reshape(K, n)).ravel())(jnp.eye(K * n))
        solve = jax.vmap(lambda mu: cn.solve_periodic(D, C, r, mu)[:2])
        return Hs.T, chain.chain_hessian(x, spec, p), solve(jnp.array([0.0, 0.5]))

    negatives = set()
    for K in (1, 2, 3):
        x = chain.replicate(xc, K) + 0.01 * rng.normal(size=(K, n))
        r = rng.normal(size=(K, n))
        Hs, Hd, (sols, negs) = both(x, jnp.asarray(r))
        Hd = np.asarray(Hd)
        assert np.max(np.abs(np.asarray(Hs) - Hd)) <= 1e-12 * np.max(np.abs(Hd))
        for mu, sol, n_neg in zip((0.0, 0.5), sols, negs, strict=True):
            A = Hd + mu * np.eye(K * n)
            ref = np.linalg.solve(A, r.ravel())
            assert np.max(np.abs(np.asarray(sol).ravel() - ref)) <= 1e-10 * np.max(np.abs(ref))
            assert int(n_neg) == int(np.sum(np.linalg.eigvalsh(A) < 0))
            negatives.add(int(n_neg) > 0)
    assert negatives == ({True, False} if kind == "P2" else {False})


def test_minimise_chain_returns_to_the_uniform_state():
    """A 6-hair P1 chain perturbed by 0.02 on every variable relaxes to the polished one-cell
    state replicated (stable at every wavenumber): energies to 1e-12, variables to 1e-8 (the
    gradient tolerance 1e-9 over the smallest eigenvalue ~0.1), no negative eigenvalue,
    quadratic convergence in a handful of steps."""
    spec = chain.p1_spec(2, 6)
    p, xc = _cell(spec, 0.6)
    x0 = chain.replicate(xc, 6) + 0.02 * np.random.default_rng(1).normal(size=(6, spec.n_vars))
    r = jax.jit(lambda x: cn.minimise_chain(x, spec, p))(x0)
    assert bool(r.converged) and int(r.failure) == 0 and int(r.n_negative) == 0
    assert abs(float(r.energy) - 6 * float(chain.energy(xc, spec, p))) < 1e-12
    assert float(jnp.max(jnp.abs(r.x - xc))) < 1e-8
    assert int(r.iterations) <= 8


def test_minimise_chain_does_not_call_a_saddle_a_minimum():
    """Started at the polished uniform P2 state at s0 = 0.7, a stationary point unstable with
    periodicity enforced: the gradient is already below tolerance, and the exact inertia of
    the 4-cell chain (one negative eigenvalue per cell, k = 0 and its multiples) makes it
    NOT_MINIMUM, not converged."""
    spec = chain.p2_spec(2, 3)
    p, xc = _cell(spec, 0.7)
    r = jax.jit(lambda x: cn.minimise_chain(x, spec, p, gtol=1e-8))(chain.replicate(xc, 4))
    assert float(r.grad_norm) <= 1e-8
    assert int(r.n_negative) > 0
    assert int(r.failure) == RESULTS.not_minimum and not bool(r.converged)
