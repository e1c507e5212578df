"""Exact-core equilibria throughput: the Newton path (jaxhair.fast_equilibria) against the
bracketed solver (jaxhair.analytic.equilibria), side by side on the same random points.

    python benchmarks/bench_analytic.py --quick      # 256 points per state
    python benchmarks/bench_analytic.py --n 4096

Random P1 and P2 points: theta uniform in (0.3, 2.9) rad, w log-uniform in (0.1, 100), D uniform
in (0.5, 4), vertical roots. Each implementation is compiled first (compile time printed
separately) and then timed on the same batch: the fast path (``equilibria_fast``: the threaded
Newton continuation and its repair tiers) as the median of 5 calls, the bracketed solver once.
Agreement is checked on every point (same valid slots, stable/pinned/touching flags; s0 and
energy differences). The last line is ``equilibria_per_second: X`` for the fast path, repairs
included.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from jaxhair import analytic as an  # noqa: E402
from jaxhair import fast_equilibria as fe  # noqa: E402
from jaxhair.params import HairParams, Scene  # noqa: E402

_REPEATS = 5


def _points(n, seed):
    rng = np.random.default_rng(seed)
    th = rng.uniform(0.3, 2.9, n)
    w = np.exp(rng.uniform(np.log(0.1), np.log(100.0), n))
    D = rng.uniform(0.5, 4.0, n)
    return HairParams(theta=jnp.asarray(th), w=jnp.asarray(w), D=jnp.asarray(D))


def _timed(fun):
    t = time.perf_counter()
    out = fun()
    jax.block_until_ready(out)
    return out, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="256 points per state")
    ap.add_argument("--n", type=int, default=2048)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    n = 256 if args.quick else args.n
    print(f"load: {os.getloadavg()}, points per state: {n}, float64")
    total_fast = total_slow = 0.0
    for state in ("P1", "P2"):
        scene = Scene(state)
        p = _points(n, args.seed)
        # first calls compile (the fast path's fallback batch too: same points, same bucket)
        _, c_new = _timed(lambda: fe.equilibria_fast(scene, p))  # noqa: B023
        _, c_old = _timed(lambda: an.equilibria(scene, p))  # noqa: B023
        # the fast path: the median of _REPEATS timed calls (one call is tens of ms, so a single
        # one is at the mercy of the scheduler); the current one: one call (seconds)
        runs = [_timed(lambda: fe.equilibria_fast(scene, p)) for _ in range(_REPEATS)]  # noqa: B023
        (eq_f, cert), t_new = runs[0][0], float(np.median([r[1] for r in runs]))
        eq_s, t_old = _timed(lambda: an.equilibria(scene, p))  # noqa: B023
        total_fast += t_new
        total_slow += t_old
        cert = np.asarray(cert)
        mism = {
            f: int(np.sum(np.any(np.asarray(getattr(eq_f, f)) != np.asarray(getattr(eq_s, f)), -1)))
            for f in ("valid", "stable", "pinned", "touching")
        }
        v = np.asarray(eq_f.valid) & np.asarray(eq_s.valid)
        ds0 = np.max(np.abs(np.asarray(eq_f.s0)[v] - np.asarray(eq_s.s0)[v]), initial=0.0)
        de = np.max(np.abs(np.asarray(eq_f.energy)[v] - np.asarray(eq_s.energy)[v]), initial=0.0)
        print(
            f"{state}: compile new {c_new:.1f} s (first call, incl. run), current {c_old:.1f} s | "
            f"run new {t_new:.3f} s ({n / t_new:.0f} points/s, certified {cert.mean():.3f}), "
            f"current {t_old:.3f} s ({n / t_old:.0f} points/s) | mismatches {mism}, "
            f"max |ds0| {ds0:.1e}, max |dE| {de:.1e}"
        )
    print(f"current_equilibria_per_second: {2 * n / total_slow:.1f}")
    print(f"equilibria_per_second: {2 * n / total_fast:.1f}")


if __name__ == "__main__":
    main()
