"""Exact floppy-hair equilibria against the discrete minimiser (Richardson in N).

python benchmarks/bench_floppy.py N LEVELS     # e.g. 1024 3 (used for benchmarks/ANALYTIC.md)
"""

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)
import jaxhair as jh  # noqa: E402
from jaxhair import analytic as an  # noqa: E402
from jaxhair import discrete, extrapolate, stability  # noqa: E402

N = int(sys.argv[1])
L = int(sys.argv[2])
for st, th, w in [
    ("P1", 120, 20.0),
    ("P1", 120, 50.0),
    ("P2", 100, 50.0),
    ("P1", 120, 200.0),
    ("P2", 100, 20.0),
    ("P2", 100, 200.0),
]:
    t = time.time()
    p = jh.HairParams(theta=jnp.asarray(np.radians(th)), w=jnp.asarray(w), D=jnp.asarray(2.0))
    sc = jh.Scene(st)
    eq = an.equilibria(sc, p)
    i = int(np.flatnonzero(np.asarray(eq.valid & eq.stable))[0])
    s0 = float(eq.s0[i])
    E = float(eq.energy[i])
    y0 = stability.exact_start(sc, p, discrete.mesh(N), s0)
    r = extrapolate.solve(sc, p, N, levels=L, y0=y0)
    dE, ds0 = float(r.energy) - E, float(r.s0) - s0
    print(
        f"{st} w={w}: exact s0 {s0:.10f} E {E:.12f} | discrete s0 {float(r.s0):.10f} "
        f"E {float(r.energy):.12f} (est. error {float(r.energy_error):.1e}) | dE {dE:.2e} "
        f"ds0 {ds0:.2e} converged {bool(r.converged)} ({time.time() - t:.0f} s)"
    )
    print("   levels E:", [float(l.energy) for l in r.levels])
