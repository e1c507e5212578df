"""XLA:CPU's fusion emitters on and off: compile time and run time of four jaxhair entry points.

jaxhair.runtime.configure() turns the emitters off (``--xla_cpu_use_fusion_emitters=false``)
because their code generation is slow to compile. This benchmark is the evidence: the same
child process runs with ``XLA_FLAGS`` naming the flag true (the XLA default) and false,
alternating (on, off, on, off, ...), the compile cache off so that every child compiles from
scratch, XLA's default optimisation level (as a user's process has it), float64. Per child:

- compile [s]: ``.lower().compile()`` of ``analytic.equilibria`` (one point) and of a jitted
  ``grad`` of ``analytic.free_energy`` (the README's example);
- run [s], best of 5 after a warm-up call: ``minimise`` (P1, 256 random points, N = 32), the
  analytic verdict grid (71 x 57), ``equilibria`` on 100 random points (best of 3), one finite
  drop (``drop.equilibrium``, 12 hairs, best of 3);
- the child's whole wall and user CPU time, and one result (the energy of point 0) that must be
  the same in both settings.

Usage:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_compile_flags.py [--pairs K]
(K pairs of children, default 2; ~3 minutes per pair on a 2-core machine). Prints one line per
child and the load beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

FLAG = "xla_cpu_use_fusion_emitters"


def child() -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import jaxhair as jh
    from jaxhair import drop

    jh.runtime.configure(compile_cache=False)

    def best(f, n=5):
        f()
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            f()
            times.append(time.perf_counter() - t0)
        return min(times)

    out = {"xla_flags": os.environ.get("XLA_FLAGS", "")}
    sc = jh.Scene("P1")
    p1 = jh.make_params(theta=jnp.radians(70.0), w=1.5, D=2.0)
    lowered = jh.equilibria.lower(sc, p1)
    t0 = time.perf_counter()
    lowered.compile()
    out["compile_equilibria_s"] = time.perf_counter() - t0
    grad = jax.jit(jax.grad(lambda w: jh.free_energy(sc, jh.HairParams(p1.theta, w, 2.0), 0.4)))
    lowered = grad.lower(1.5)
    t0 = time.perf_counter()
    lowered.compile()
    out["compile_grad_free_energy_s"] = time.perf_counter() - t0

    rng = np.random.default_rng(0)
    b = 256
    p = jh.HairParams(
        jnp.asarray(np.radians(rng.uniform(60, 120, b))), jnp.asarray(rng.uniform(0.5, 3, b)), 2.0
    )
    mesh = jh.mesh(32)
    res = {}

    def run_min():
        res["r"] = jh.minimise.minimise(sc, p, mesh)
        jax.block_until_ready(res["r"].energy)

    out["run_minimise_B256_N32_s"] = best(run_min)
    out["energy_point0"] = float(res["r"].energy[0])
    grid = jh.HairParams(
        theta=jnp.radians(jnp.linspace(20, 160, 71)), w=jnp.linspace(0.2, 3.0, 57), D=2.0
    )
    out["run_verdict_grid_71x57_s"] = best(
        lambda: jax.block_until_ready(jh.analytic_verdict_grid(sc, grid).partial_metastable)
    )
    pe = jh.HairParams(
        jnp.asarray(np.radians(rng.uniform(60, 120, 100))),
        jnp.asarray(rng.uniform(0.5, 3, 100)),
        2.0,
    )
    out["run_equilibria_100_s"] = best(lambda: jax.block_until_ready(jh.equilibria(sc, pe).s0), 3)
    out["run_drop_12_hairs_s"] = best(
        lambda: drop.equilibrium(np.radians(110.0), 1.0, 2.0, n_hairs=12, area=40.0), 3
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child()))
        return
    base = " ".join(f for f in os.environ.get("XLA_FLAGS", "").split() if FLAG not in f)
    print(f"nproc {os.cpu_count()}, python {sys.version.split()[0]}")
    for _ in range(args.pairs):
        for value in ("true", "false"):
            env = dict(os.environ, XLA_FLAGS=f"{base} --{FLAG}={value}".strip())
            env["JAXHAIR_CACHE_DIR"] = "off"
            load0 = os.getloadavg()[0]
            t0 = time.perf_counter()
            u0 = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
            proc = subprocess.run(
                [sys.executable, __file__, "--child"],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            wall = time.perf_counter() - t0
            user = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - u0
            rec = json.loads(proc.stdout.strip().splitlines()[-1])
            rec.update(fusion_emitters=value, child_wall_s=wall, child_user_s=user, load=load0)
            print(json.dumps({k: round(v, 4) if k.endswith("_s") else v for k, v in rec.items()}))
            sys.stdout.flush()


if __name__ == "__main__":
    main()
