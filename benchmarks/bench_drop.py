"""Finite drops on a row of hairs (jaxhair.drop): hysteresis and retention force against the
flexibility w and the tilt Omega, and the cost of a protocol.

    python benchmarks/bench_drop.py [--quick]

Writes benchmarks/drop_results.json and benchmarks/drop_hysteresis.png and prints a table.
Every loop: 24 hairs, D = 2, 8 segments per hair, placed at A = 120 L^2 on the span nearest
90 deg, shrunk to A = 8 and grown back, 200 steps each way (--quick: 12 hairs, 40 steps).
The timing line runs the default protocol twice (cold: compile included; warm) side by side.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

from jaxhair import drop, runtime  # noqa: E402

runtime.configure()
HERE = Path(__file__).resolve().parent
DEG = math.pi / 180.0


def one(theta, w, omega, hairs, steps, a_min, a_max):
    t0 = time.perf_counter()
    loop = drop.hysteresis(
        theta * DEG,
        w,
        2.0,
        omega * DEG,
        n_hairs=hairs,
        area_min=a_min,
        area_max=a_max,
        steps=steps,
    )
    s = drop.loop_summary(loop)
    sliding = (loop.gap_codes > 0).sum(axis=1)  # gaps with a sliding contact, per step
    shrink = loop.branch == -1
    first = np.nonzero(shrink & (sliding > 0))[0]
    s.update(
        steps_with_p1=int((sliding > 0).sum()),
        most_p1_gaps=int(sliding.max()) if sliding.size else 0,
        first_p1_area=float(loop.area[first[0]]) if first.size else None,
        theta_deg=theta,
        w=w,
        omega_deg=omega,
        wall_s=time.perf_counter() - t0,
        area_error_max=float(loop.area_error.max()),
        n_steps=int(loop.area.size),
    )
    return s, loop


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    hairs, steps, a_min, a_max = (12, 40, 6.0, 60.0) if args.quick else (24, 200, 8.0, 120.0)
    load0 = os.getloadavg()[0]
    rows = []
    # cost: the default protocol cold (compile) and warm, side by side
    cold, _ = one(120.0, 1.0, 0.0, hairs, steps, a_min, a_max)
    warm, _ = one(120.0, 1.0, 0.0, hairs, steps, a_min, a_max)
    timing = {"cold_s": cold["wall_s"], "warm_s": warm["wall_s"], "steps": 2 * steps}
    loops = {}
    for theta in (110.0, 120.0, 130.0):
        for w in (0.05, 0.5, 1.0, 1.5, 2.0):
            s, loop = one(theta, w, 0.0, hairs, steps, a_min, a_max)
            rows.append(s)
            loops[(theta, w, 0.0)] = loop
    for omega in (2.5, 5.0, 10.0):
        for w in (0.05, 1.0):
            s, loop = one(120.0, w, omega, hairs, steps, a_min, a_max)
            rows.append(s)
            loops[(120.0, w, omega)] = loop
    out = {
        "machine": {
            "nproc": os.cpu_count(),
            "cpu": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "jax": jax.__version__,
            "load_start": load0,
            "load_end": os.getloadavg()[0],
        },
        "setup": {
            "hairs": hairs,
            "steps_each_way": steps,
            "area_min": a_min,
            "area_max": a_max,
            "D": 2.0,
            "segments": 8,
        },
        "timing": timing,
        "rows": rows,
    }
    name = "drop_results_quick.json" if args.quick else "drop_results.json"
    (HERE / name).write_text(json.dumps(out, indent=1))
    fmt = lambda v: "   -   " if v is None else f"{v:7.2f}"  # noqa: E731
    print(
        f"timing: cold {timing['cold_s']:.1f} s, warm {timing['warm_s']:.1f} s for "
        f"{2 * steps} steps; load {load0:.2f} -> {os.getloadavg()[0]:.2f}"
    )
    print(
        "theta    w   Omega | adv L  adv R (bound) | rec L   rec R | f_right f_left | "
        "P1 from A (most gaps) | stop"
    )
    for r in rows:
        adv = r["advancing_deg"]
        bound = r["advancing_bound_deg"]
        rec = r["receding_deg"]
        f = r["retention_force"]
        print(
            f"{r['theta_deg']:5.0f} {r['w']:5.2f} {r['omega_deg']:5.1f} | {fmt(adv['left'])} "
            f"{fmt(adv['right'])} ({fmt(bound['left'])}/{fmt(bound['right'])}) | "
            f"{fmt(rec['left'])} {fmt(rec['right'])} | {fmt(f['right'])} {fmt(f['left'])} | "
            f"{fmt(r['first_p1_area'])} ({r['most_p1_gaps']}) | {r['stopped'] or '-'}"
        )
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        for theta in (110.0, 120.0, 130.0):
            ws = [r["w"] for r in rows if r["theta_deg"] == theta and r["omega_deg"] == 0.0]
            rec = [
                r["receding_deg"]["left"]
                for r in rows
                if r["theta_deg"] == theta and r["omega_deg"] == 0.0
            ]
            adv = [
                r["advancing_bound_deg"]["left"]
                if r["advancing_deg"]["left"] is None
                else r["advancing_deg"]["left"]
                for r in rows
                if r["theta_deg"] == theta and r["omega_deg"] == 0.0
            ]
            axes[0].plot(
                ws,
                [math.nan if v is None else v for v in rec],
                "o-",
                label=f"receding, theta_Y = {theta:.0f}",
            )
            axes[0].plot(ws, adv, "^--", label=f"advancing (or largest reached), {theta:.0f}")
        axes[0].set_xlabel("w")
        axes[0].set_ylabel("angle [deg]")
        axes[0].legend(fontsize=6)
        loop = loops[(120.0, 1.0, 10.0)]
        for edge, color in (("left", "#d62728"), ("right", "#1f77b4")):
            axes[1].plot(
                loop.area, getattr(loop, f"theta_{edge}") / DEG, color=color, label=f"{edge} edge"
            )
        axes[1].set_xlabel("area A / L^2")
        axes[1].set_ylabel("apparent angle [deg]")
        axes[1].set_title("theta_Y = 120, w = 1, Omega = 10 deg", fontsize=9)
        axes[1].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(
            HERE / ("drop_hysteresis_quick.png" if args.quick else "drop_hysteresis.png"), dpi=120
        )
    except Exception as err:  # noqa: BLE001 - the table is the result; the figure is a view
        print(f"figure not written: {err}")


if __name__ == "__main__":
    main()
