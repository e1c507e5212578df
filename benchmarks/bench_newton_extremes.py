"""Newton (jaxhair.newton) against L-BFGS (jaxhair.minimise) on the stiff and extreme grid of
``bench_extremes.py``'s minimiser section: w in [1e-3, 50], theta in [1, 179] deg, D in
[0.05, 100], tilt -30 / 0 / 30 deg (P1), starts s0 = 0.1, 0.5, 0.9; float64, gtol 1e-9.

Per state and N: points converged by each solver, agreement where both converge to the same
state (energy, s0), points converged by L-BFGS but not by Newton (listed with Newton's failure
code), and Newton results reported converged with a non-finite field (must be none).

Usage: python benchmarks/bench_newton_extremes.py [--ns 8,32]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_extremes import DEG, minimiser_points  # noqa: E402

from jaxhair import discrete as dd  # noqa: E402
from jaxhair import minimise as mm  # noqa: E402
from jaxhair import newton as nw  # noqa: E402
from jaxhair import runtime  # noqa: E402
from jaxhair.params import HairParams, Scene  # noqa: E402

runtime.configure()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ns", default="8,32")
    args = ap.parse_args(argv)
    print(json.dumps({"nproc": os.cpu_count(), "load": os.getloadavg(), "jax": jax.__version__}))
    for state in ("P1", "P2"):
        pts = minimiser_points(state, quick=False)
        scene = Scene(state, tilted=state == "P1")
        om = pts[:, 3] * DEG if state == "P1" else 0.0 * pts[:, 3]
        p = HairParams(
            *(jnp.asarray(x) for x in (pts[:, 0] * DEG, pts[:, 1], pts[:, 2], om)),
            jnp.zeros(len(pts)),
        )
        s0 = jnp.asarray(pts[:, 4])
        for n in (int(v) for v in args.ns.split(",")):
            mesh = dd.mesh(n)
            t = time.perf_counter()
            a = mm.minimise(scene, p, mesh, s0=s0)
            t_a = time.perf_counter() - t
            t = time.perf_counter()
            b = nw.minimise_newton(scene, p, mesh, s0=s0)
            t_b = time.perf_counter() - t
            ca, cb = np.asarray(a.converged), np.asarray(b.converged)
            same = ca & cb & (np.asarray(a.state) == np.asarray(b.state))
            de = np.abs(np.asarray(a.energy) - np.asarray(b.energy))[same]
            ds = np.abs(np.asarray(a.s0) - np.asarray(b.s0))[same]
            fields = ("energy", "s0", "alpha", "psi0", "psi_tip", "x_tip", "grad_norm")
            finite = np.all([np.isfinite(np.asarray(getattr(b, f))) for f in fields], axis=0)
            lost = np.flatnonzero(ca & ~cb)
            lost_codes = Counter(nw.minimise.failure_reason(int(b.failure[i])) for i in lost)
            differ = np.flatnonzero(ca & cb & ~same)
            print(
                f"[{state} N={n}] {len(pts)} points: L-BFGS converged {ca.sum()} ({t_a:.1f} s "
                f"incl. compile), Newton {cb.sum()} ({t_b:.1f} s); same state {same.sum()}, there "
                f"max |dE| {de.max() if de.size else 0:.1e}, max |ds0| "
                f"{ds.max() if ds.size else 0:.1e}; both converged to different states "
                f"{differ.size}; converged by L-BFGS only {lost.size} {dict(lost_codes)}; by "
                f"Newton only {int((cb & ~ca).sum())}; Newton converged with a non-finite field "
                f"{int((cb & ~finite).sum())}",
                flush=True,
            )
            for i in lost[:12]:
                print(
                    f"    lost: theta {pts[i, 0]:g} w {pts[i, 1]:g} D {pts[i, 2]:g} omega "
                    f"{pts[i, 3]:g} s0 {pts[i, 4]:g}: L-BFGS {mm.state_name(int(a.state[i]))}, "
                    f"Newton {nw.minimise.failure_reason(int(b.failure[i]))}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
