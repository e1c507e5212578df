"""Chains of M hairs: block-structured Newton (jaxhair.chain_newton) against L-BFGS on the same
energy, start and tolerance; and the Bloch stability of the periodic chain at M = 128.

For P1 (one hair per cell, K = M cells) and P2 (two hairs per cell, K = M/2), N = 32 segments a
hair (16 + 16), D = 2, w = 1.2: the uniform state at s0 = 0.6 (P1; 0.3 for P2, where the
doublet is stable at every wavenumber) is polished at fixed contacts
(theta is the angle that makes it an equilibrium), copied K times and perturbed by seeded noise
of amplitude 0.02 on every variable. Both solvers start there and stop at |grad E| <= 1e-9:

* Newton: :func:`jaxhair.chain_newton.minimise_chain` (block Hessian, block Thomas with a border
  cell, exact inertia of the chain Hessian);
* L-BFGS: the one-evaluation state machine of :mod:`jaxhair.minimise` (``minimise.step``, memory
  10, initial inverse Hessian w^2 I: the bending Hessian's inverse) on the flattened chain.

Times are medians of 3 runs after one compiling run, float64, in one process. The Bloch part
times :func:`jaxhair.chain.stability` at the 128 wavenumbers of a 128-cell chain
(:func:`jaxhair.chain.chain_wavenumbers`) and compares its verdict with the exact negative
eigenvalue count of the whole 128-hair chain from the Newton solver's elimination.

Usage: python benchmarks/bench_chain_newton.py [--quick]   (--quick: M = 8, 16, 32)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxhair import chain, runtime  # noqa: E402
from jaxhair import chain_newton as cn  # noqa: E402
from jaxhair import minimise as mm  # noqa: E402
from jaxhair.params import HairParams  # noqa: E402

runtime.configure()
DEG = math.pi / 180.0
GTOL = 1e-9


def log(*a):
    print(*a, flush=True)


def cell(kind):
    spec = chain.p1_spec(16, 16) if kind == "P1" else chain.p2_spec(16, 16)
    p = HairParams(*(jnp.float64(v) for v in (100 * DEG, 1.2, 2.0, 0.0, 0.0)))
    s0 = 0.6 if kind == "P1" else 0.3  # stable uniform states (chain.stability)
    pol = chain.polish_at_contacts(chain.from_analytic(spec, p, s0), spec, p)
    return spec, dataclasses.replace(p, theta=pol.theta), pol.x


def lbfgs_chain(spec, params, x0, max_evals=20000):
    """(energy, grad norm, evaluations, converged) of L-BFGS on the flattened chain."""
    shape = x0.shape
    fun = lambda v: chain.energy(v.reshape(shape), spec, params)  # noqa: E731
    vg1 = jax.value_and_grad(fun)

    def vg(X):
        f, g = vg1(X[0])
        return f[None], g[None]

    opt = mm.SolverOptions(gtol=GTOL, max_iter=max_evals, max_evals=max_evals)
    h0 = jnp.full((1,), params.w**2)
    w1 = jnp.ones((1,))
    it, mem = mm.empty_state(x0.reshape(1, -1), h0, opt)
    it, mem = jax.lax.while_loop(
        lambda c: ~c[0].done[0], lambda c: mm.step(vg, *c, h0, w1, opt), (it, mem)
    )
    return it.f[0], jnp.sqrt(it.gg[0]), it.nfev[0], (it.code[0] == 0) & (it.gg[0] <= GTOL**2)


def timed(fn, *args):
    t = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t
    ts = []
    for _ in range(3):
        t = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t)
    return out, float(np.median(ts)), first


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    ms = (8, 16, 32) if args.quick else (8, 16, 32, 64, 128)
    env = {
        "command": "python " + " ".join(sys.argv),
        "nproc": os.cpu_count(),
        "cpu": platform.processor() or platform.machine(),
        "load_average_at_start": os.getloadavg(),
        "jax": jax.__version__,
    }
    log("[env]", json.dumps(env))
    rows = []
    for kind in ("P1", "P2"):
        spec, params, xc = cell(kind)
        e_cell = float(chain.energy(xc, spec, params))
        newton = jax.jit(lambda x, spec=spec, params=params: cn.minimise_chain(x, spec, params))
        lbfgs = jax.jit(lambda x, spec=spec, params=params: lbfgs_chain(spec, params, x))
        for m in ms:
            K = m if kind == "P1" else m // 2
            rng = np.random.default_rng(m)
            x0 = chain.replicate(xc, K) + 0.02 * rng.normal(size=(K, spec.n_vars))
            r, t_n, c_n = timed(newton, x0)
            (fl, gl, evl, okl), t_l, c_l = timed(lbfgs, x0)
            row = {
                "state": kind,
                "hairs": m,
                "cells": K,
                "vars": K * spec.n_vars,
                "newton_iterations": int(r.iterations),
                "newton_evaluations": int(r.evaluations),
                "newton_seconds": t_n,
                "newton_compile_plus_first_seconds": c_n,
                "newton_converged": bool(r.converged),
                "newton_n_negative": int(r.n_negative),
                "newton_energy_minus_uniform": float(r.energy) - K * e_cell,
                "lbfgs_evaluations": int(evl),
                "lbfgs_seconds": t_l,
                "lbfgs_converged": bool(okl),
                "lbfgs_energy_minus_newton": float(fl - r.energy),
            }
            rows.append(row)
            log(
                f"[chain] {kind} M={m:4d} (K={K:3d}, {row['vars']:5d} vars): Newton "
                f"{row['newton_iterations']:2d} iterations, {row['newton_evaluations']:2d} evals, "
                f"{t_n:7.3f} s, converged {row['newton_converged']}, negative eigenvalues "
                f"{row['newton_n_negative']}, E - K E_cell {row['newton_energy_minus_uniform']:.1e}"
                f" | L-BFGS {row['lbfgs_evaluations']:5d} evals, {t_l:7.3f} s, converged "
                f"{row['lbfgs_converged']}, E - E_newton {row['lbfgs_energy_minus_newton']:.1e}"
            )
    # Bloch stability of the periodic P1 chain at M = 128, against the whole chain's inertia
    spec, params, xc = cell("P1")
    k = chain.chain_wavenumbers(128)
    stab = jax.jit(lambda x: chain.stability(x, spec, params, k))
    st, t_b, c_b = timed(stab, xc)
    x128 = chain.replicate(xc, 128)

    def inertia(x):
        D, C = cn.chain_blocks(x, spec, params)
        return cn.solve_periodic(D, C, jnp.zeros_like(x), 0.0)[1]

    n_neg, t_i, c_i = timed(jax.jit(inertia), x128)
    log(
        f"[bloch] P1, 128-cell chain: chain.stability at its 128 wavenumbers {t_b:.3f} s "
        f"(compile + first {c_b:.1f} s): {chain.verdict(st)}; the whole chain's Hessian by "
        f"block elimination {t_i:.3f} s: {int(n_neg)} negative eigenvalues"
    )
    log(
        json.dumps(
            {"env": env, "rows": rows, "bloch_seconds": t_b, "inertia_seconds": t_i}, indent=None
        )
    )


if __name__ == "__main__":
    main()
