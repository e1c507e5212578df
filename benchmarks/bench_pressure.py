"""Benchmark and checks of the Laplace-pressure model (results in benchmarks/PRESSURE.md).

1. Cost: batched discrete minimisation of P1 with and without the pressure terms on the same
   mesh and points (ratio, measured side by side after compilation), and the energy+gradient
   evaluation alone.
2. Discrete F verdicts (jaxhair.suspended) against the analytic F lines of jaxhair.laplace on a
   (theta, w) grid: F is metastable iff theta > 90 deg + beta + |psi_tip| (KKT on the face the
   tip leans away from; the other face's Gibbs test is weaker) and the bent/straight F is
   stable; disagreements must lie within the O(h^2) band of the line.
3. Chain of two hairs per period in F (uniform and alternating modes): where each mode's
   smallest Hessian eigenvalue crosses zero, i.e. which wavelength buckles first.

Run: PYTHONPATH=. python benchmarks/bench_pressure.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from jaxhair import discrete, laplace, minimise, pressure, runtime, suspended  # noqa: E402
from jaxhair.params import HairParams, Scene  # noqa: E402

DEG = math.pi / 180


def _params(theta, w, D, P, om=None):
    th = jnp.asarray(theta)
    z = jnp.zeros_like(th)
    return HairParams(
        theta=th,
        w=jnp.broadcast_to(jnp.asarray(w), th.shape),
        D=jnp.broadcast_to(jnp.asarray(D), th.shape),
        omega=z if om is None else jnp.broadcast_to(jnp.asarray(om), th.shape),
        a_over_dy=z,
        pressure=jnp.broadcast_to(jnp.asarray(P), th.shape),
    )


def bench_cost(n_points, n_segments, repeats):
    rng = np.random.default_rng(0)
    theta = rng.uniform(95, 140, n_points) * DEG
    w = rng.uniform(1.0, 2.5, n_points)
    mesh = discrete.mesh(n_segments, n_lower=n_segments // 2)
    out = {}
    for name, scene in (
        ("flat", Scene(tilted=True)),
        ("pressure", Scene(tilted=True, pressure=True)),
    ):
        p = _params(theta, w, 2.0, 0.1)
        if name == "flat":
            p = HairParams(p.theta, p.w, p.D, p.omega, p.a_over_dy)  # no pressure leaf
        y0 = jnp.broadcast_to(discrete.initial_guess(scene, HairParams(1.0, 1.0, 2.0), mesh, 0.6),
                              (n_points, mesh.n_vars))  # fmt: skip
        res = minimise.minimise(scene, p, mesh, y0)  # compile
        jax.block_until_ready(res.y)
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            res = minimise.minimise(scene, p, mesh, y0)
            jax.block_until_ready(res.y)
            ts.append(time.perf_counter() - t)
        vg = jax.jit(
            jax.vmap(
                jax.value_and_grad(
                    lambda y, q, scene=scene: discrete.energy(y=y, scene=scene, params=q, mesh=mesh)
                )
            )
        )
        jax.block_until_ready(vg(res.y, p))
        tg = []
        for _ in range(repeats * 5):
            t = time.perf_counter()
            jax.block_until_ready(vg(res.y, p))
            tg.append(time.perf_counter() - t)
        out[name] = {
            "solve_ms_per_point": 1e3 * min(ts) / n_points,
            "value_and_grad_us_per_point": 1e6 * min(tg) / n_points,
            "median_iterations": float(np.median(np.asarray(res.iterations))),
            "converged_fraction": float(np.mean(np.asarray(res.converged))),
        }
    out["ratio_solve"] = out["pressure"]["solve_ms_per_point"] / out["flat"]["solve_ms_per_point"]
    out["ratio_value_and_grad"] = (
        out["pressure"]["value_and_grad_us_per_point"] / out["flat"]["value_and_grad_us_per_point"]
    )
    out.update(n_points=n_points, n_segments=n_segments, n_lower=n_segments // 2, P=0.1)
    return out


def bench_f_verdicts(n_theta, n_w, n_segments, pressures):
    scene = Scene(tilted=True, pressure=True)
    mesh = suspended.f_mesh(n_segments)
    run = jax.jit(jax.vmap(lambda p: suspended.f_state(scene, p, mesh)))
    ex = jax.jit(jax.vmap(lambda w, P: laplace.depinning_theta(w=w, P=P, D=2.0, omega=0.0)))
    out = []
    for P in pressures:
        th = np.linspace(95, 175, n_theta) * DEG
        ws = np.linspace(0.2, 3.5, n_w)
        T, W = np.meshgrid(th, ws, indexing="ij")
        p = _params(T.ravel(), W.ravel(), 2.0, P)
        t = time.perf_counter()
        f = jax.tree_util.tree_map(np.asarray, run(p))
        dt = time.perf_counter() - t
        line = np.asarray(ex(jnp.asarray(ws), jnp.full(n_w, P)))
        analytic = T > line[None, :]
        disc = f.metastable.reshape(T.shape)
        bad = disc != analytic
        dist = np.abs(T - line[None, :])[bad] / DEG if bad.any() else np.zeros(0)
        out.append(
            {
                "P": P,
                "grid": [n_theta, n_w],
                "n_segments": n_segments,
                "points": int(T.size),
                "disagree": int(bad.sum()),
                "max_distance_deg_of_disagreeing_points": float(dist.max()) if dist.size else 0.0,
                "converged_fraction": float(f.converged.mean()),
                "seconds_incl_compile": dt,
            }
        )
    return out


def _chain2_energy(dpsi, w, D, P, n):
    """Two hairs per period 2D in F (tips pinned): bending + arcs between neighbouring tips
    (arc_energy + P int z dx along the chords), relative to straight F. dpsi: (2, n)."""
    h = 1.0 / n
    psi = jnp.concatenate([jnp.zeros((2, 1)), jnp.cumsum(dpsi, axis=1)], axis=1)
    s, c = jnp.sin(psi), jnp.cos(psi)
    xt = h * (jnp.sum(s, 1) - 0.5 * (s[:, 0] + s[:, -1]))
    zt = h * (jnp.sum(c, 1) - 0.5 * (c[:, 0] + c[:, -1]))
    bend = 0.5 * jnp.sum(dpsi**2) / (w * w * h)
    e = bend
    for a, b in ((0, 1), (1, 0)):
        xa, za = a * D + xt[a], zt[a]
        xb, zb = (a + 1) * D + xt[b], zt[b]
        cl = jnp.sqrt((xb - xa) ** 2 + (zb - za) ** 2)
        e = e + pressure.arc_energy(cl, P) + P * pressure.chord_z_dx(xa, za, xb, zb)
    return e - 2.0 * (pressure.arc_energy(D, P) + P * D)


def bench_chain_modes(n_segments, pressures, D=2.0):
    from scipy import optimize

    n = n_segments
    z = jnp.zeros((2, n))

    @jax.jit
    def mode_eigs(w, P):
        H = jax.hessian(lambda v: _chain2_energy(v.reshape(2, n), w, D, P, n))(z.ravel())
        H = H.reshape(2, n, 2, n)
        Hu = 0.5 * (H[0, :, 0] + H[0, :, 1] + H[1, :, 0] + H[1, :, 1])  # uniform (a, a)
        Ha = 0.5 * (H[0, :, 0] - H[0, :, 1] - H[1, :, 0] + H[1, :, 1])  # alternating (a, -a)
        return jnp.linalg.eigvalsh(Hu)[0], jnp.linalg.eigvalsh(Ha)[0]

    out = []
    for P in pressures:
        wb = float(laplace.buckling_w(P, D))
        res = {"P": P, "w_B_exact": wb}
        for k, name in ((0, "uniform"), (1, "alternating")):
            f = lambda w, k=k, P=P: float(mode_eigs(w, P)[k])  # noqa: E731
            res[f"{name}_buckling_w"] = optimize.brentq(f, 0.3 * wb, 1.5 * wb, xtol=1e-12)
        out.append(res)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "pressure.json"))
    args = ap.parse_args()
    runtime.configure()
    res = {"load": os.getloadavg()}
    q = args.quick
    res["chain_modes"] = bench_chain_modes(16 if q else 32, (0.05, 0.1, 0.2, 0.4))
    print(json.dumps(res["chain_modes"], indent=1), flush=True)
    res["cost"] = bench_cost(64 if q else 256, 32, 2 if q else 3)
    print(json.dumps(res["cost"], indent=1), flush=True)
    res["f_verdicts"] = bench_f_verdicts(
        21 if q else 41, 15 if q else 34, 16 if q else 32, (0.1, 0.2)
    )
    print(json.dumps(res["f_verdicts"], indent=1), flush=True)
    res["load_after"] = os.getloadavg()
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
