"""The large-drop law on a finite drop: energy per added width against 1 + E/D + cos(theta_app).

A 2D drop of fixed area A on a row of M hairs, placed over K gaps and relaxed
(`jaxhair.drop.equilibrium(..., span=K)`), for a range of K. Adding one pitch D of width at
fixed area changes the drop's energy by ``dE/dW = cos(theta_app) + 1 + E_s/D`` per unit width
in the large-drop limit (PHYSICS.md, "Finite drops"; `jaxhair.apparent`): the cap gives up
``-cos(theta_app)`` of length per width, the composite surface under the drop costs
``1 + E_s/D`` (the flat interface of F plus the state's energy E_s per hair relative to F). The
script prints, per pair of consecutive spans whose drops are metastable, the measured
``(E(K+1) - E(K)) / D`` and that prediction with cos(theta_app) averaged over the two drops and
E_s the exact P1 energy of the row's hairs at P = 0 (`jaxhair.equilibria`); the drop's
pressure P beside it (the law is its P -> 0 limit). Where the minimum-energy span would be
(cos(theta_app) = -1 - E_s/D, the apparent angle theta* of `jaxhair point --json`) is printed
too.

Usage:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_drop_large.py [--theta 95] [--w 2]
        [--area 230] [--hairs 24] [--spans 6-16]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxhair as jh  # noqa: E402
from jaxhair import apparent, drop  # noqa: E402
from jaxhair.results import message  # noqa: E402

DEG = math.pi / 180.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--theta", type=float, default=95.0, help="Young angle [deg]")
    ap.add_argument("--w", type=float, default=2.0)
    ap.add_argument("--D", type=float, default=2.0)
    ap.add_argument("--area", type=float, default=230.0, help="liquid area [L^2]")
    ap.add_argument("--hairs", type=int, default=24)
    ap.add_argument("--spans", default="6-16", help="first-last span K [gaps]")
    args = ap.parse_args()
    jh.runtime.configure()
    th, D = args.theta * DEG, args.D
    eq = jh.equilibria(jh.Scene("P1"), jh.make_params(theta=th, w=args.w, D=D))
    ok = np.asarray(eq.valid & eq.stable & eq.pinned)
    e_s = float(np.asarray(eq.energy)[ok][0])
    star = apparent.apparent_angle(e_s, D)
    print(
        f"nproc {os.cpu_count()}, load {os.getloadavg()[0]:.2f}; theta_Y {args.theta} deg, "
        f"w {args.w}, D {D}, A {args.area}, M {args.hairs}"
    )
    print(
        f"P1 energy per hair relative to F E_s = {e_s:.6f}; "
        f"theta* = {float(star.theta_app) / DEG:.2f} deg"
    )
    lo, hi = (int(x) for x in args.spans.split("-"))
    rows = []
    for k in range(lo, hi + 1):
        t0 = time.perf_counter()
        d = drop.equilibrium(th, args.w, D, n_hairs=args.hairs, area=args.area, span=k)
        r = d.result
        codes = "".join("FabP"[c] if c >= 0 else "." for c in d.gap_codes)
        theta_app = 0.5 * (float(r.margins.theta_left) + float(r.margins.theta_right))
        rows.append((d.i_right - d.i_left, float(r.energy), theta_app, bool(r.metastable)))
        print(
            f"K {k} -> span {d.i_right - d.i_left}: E {float(r.energy):.6f}, theta_app "
            f"{theta_app / DEG:.3f} deg, P {float(r.margins.pressure):.4f}, metastable "
            f"{bool(r.metastable)} ({message(int(r.reason))}), gaps {codes} "
            "(a = P1+, b = P1-, P = P2) "
            f"[{time.perf_counter() - t0:.1f} s]"
        )
    print("pair | (E(K+1) - E(K)) / D | 1 + E_s/D + mean cos(theta_app) | difference")
    for (k0, e0, t0_, m0), (k1, e1, t1, m1) in zip(rows, rows[1:], strict=False):
        if not (m0 and m1 and k1 == k0 + 1):
            continue
        measured = (e1 - e0) / D
        predicted = 1.0 + e_s / D + 0.5 * (math.cos(t0_) + math.cos(t1))
        print(f"{k0}->{k1} | {measured:.5f} | {predicted:.5f} | {measured - predicted:+.5f}")


if __name__ == "__main__":
    main()
