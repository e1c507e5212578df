"""Benchmarks and maps for jaxhair.dynamics (issue 13; results in benchmarks/DYNAMICS.md).

Sections (each prints one JSON line and is stored in benchmarks/dynamics_results.json):

  explicit  diffrax (Tsit5 + PID + events) against a hand-written forward-Euler scheme with
            the same projection and flooding rule, side by side on the same batch: wall time,
            steps (RHS evaluations) and agreement of the final states.
  converge  the tilted uniform P1 at the Fig. 5 point against the analytic singlet, N = 8..32.
  mobility  outcome fractions at the Fig. 5 point (vertical) for contact mobility 0.1, 1, 10.
  map       probability of reaching uniform P1 against tilt x noise amplitude (>= 64 seeds a
            point, one batch per point), and a theta slice near 90 deg.

    PYTHONPATH=. python benchmarks/bench_dynamics.py [--quick] [--only explicit,map,...]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from functools import partial
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxhair import analytic, runtime  # noqa: E402
from jaxhair import chain_energy as ce  # noqa: E402
from jaxhair import dynamics as dy  # noqa: E402
from jaxhair.params import HairParams, Scene  # noqa: E402

runtime.configure()
HERE = Path(__file__).resolve().parent
DEG = math.pi / 180.0


def _params(theta_deg, w, D, omega_deg, n):
    f = lambda v: jnp.full((n,), float(v))  # noqa: E731
    return HairParams(f(theta_deg * DEG), f(w), f(D), f(omega_deg * DEG), f(0.0))


def _states(seeds, m, n, noise, base_seed=0):
    root = jax.random.PRNGKey(base_seed)
    keys = jnp.stack([jax.random.fold_in(root, s) for s in seeds])
    return jax.vmap(lambda k: dy.initial_state(k, m, n, noise))(keys)


# ---------------------------------------------------------------- hand-written explicit scheme


@partial(jax.jit, static_argnames=("max_steps",))
def euler(states, params, dt, gtol, max_steps: int):
    """Forward Euler on the same projected flow (jaxhair.dynamics.velocity), with the flooding
    rule applied after every step (a gap floods when min(a, b) <= 0), stopping at the same
    steady-state test (RMS velocity per hair < gtol). vmapped over the batch."""

    def one(st, p):
        m = st.a.shape[0]

        def body(c):
            s, fl, k, _ = c
            v = dy.velocity(s, fl, p)
            s = jax.tree_util.tree_map(lambda x, dx: x + dt * dx, s, v)
            new = ~fl & (jnp.minimum(s.a, s.b) <= 0.0)
            fl = fl | new
            s = s._replace(a=jnp.where(fl, 0.0, s.a), b=jnp.where(fl, 0.0, s.b))
            return s, fl, k + 1, dy._rms(v)

        def cond(c):
            return (c[2] < max_steps) & (c[3] >= gtol)

        init = (st, jnp.zeros((m,), bool), jnp.int32(0), jnp.asarray(1.0))
        s, fl, k, r = jax.lax.while_loop(cond, body, init)
        return s, fl, k, r

    return jax.vmap(one)(states, params)


def bench_explicit(quick):
    m, n, nseeds = (16, 8, 4) if quick else (32, 12, 8)
    seeds = list(range(nseeds))
    out = {"hairs": m, "segments": n, "seeds": nseeds, "cases": []}
    for omega in (0.0, 5.0):
        p = _params(90.0, 0.98, 2.0, omega, nseeds)
        st = _states(seeds, m, n, 1e-3)
        opts = dy.DynamicsOptions()
        dy.relax(dy.start(st), p, opts=opts)  # compile
        t0 = time.perf_counter()
        fl = dy.relax(dy.start(st), p, opts=opts)
        jax.block_until_ready(fl.state.q)
        t_dfx = time.perf_counter() - t0
        ref = dy.summary(fl, p, seeds, opts)
        case = {
            "omega_deg": omega,
            "diffrax_s": t_dfx,
            "diffrax_steps_mean": float(np.mean(np.asarray(fl.steps))),
            "diffrax_rhs_evals_mean": 6.0 * float(np.mean(np.asarray(fl.steps))),
            "euler": [],
        }
        for dt in (0.03, 0.1, 0.25, 0.5, 1.0):
            max_steps = int(2e4 / dt) if not quick else int(1e4 / dt)
            res = euler(st, p, dt, opts.gtol, max_steps)  # compile + run once
            t0 = time.perf_counter()
            res = euler(st, p, dt, opts.gtol, max_steps)
            jax.block_until_ready(res[0].q)
            t_e = time.perf_counter() - t0
            s_e, fl_e, k_e, r_e = res
            eflow = dy.Flow(
                s_e,
                fl_e,
                jnp.asarray(k_e * dt, float),
                r_e < opts.gtol,
                jnp.zeros(nseeds, jnp.int32),
                k_e,
                jnp.sum(fl_e, -1),
            )
            summ = dy.summary(eflow, p, seeds, opts)
            same = [
                a["gap_states"] == b["gap_states"]
                for a, b in zip(ref["runs"], summ["runs"], strict=True)
            ]
            de = [
                abs(a["energy_per_hair"] - b["energy_per_hair"])
                for a, b in zip(ref["runs"], summ["runs"], strict=True)
            ]
            case["euler"].append(
                {
                    "dt": dt,
                    "wall_s": t_e,
                    "steps_mean": float(np.mean(np.asarray(k_e))),
                    "finite": bool(np.all(np.isfinite(np.asarray(s_e.q)))),
                    "steady": int(np.sum(np.asarray(r_e) < opts.gtol)),
                    "same_gap_labels": int(sum(same)),
                    "max_dE_per_hair": float(max(de)),
                    "speed_ratio_euler_over_diffrax": t_e / t_dfx,
                }
            )
        out["cases"].append(case)
    return out


# ---------------------------------------------------------------- convergence in N


def bench_converge(quick):
    p1 = HairParams(math.pi / 2, 0.98, 2.0, 5.0 * DEG)
    eq = analytic.equilibria(Scene("P1", tilted=True), p1)
    s0 = float(np.asarray(eq.s0)[np.asarray(eq.stable)][0])
    f_exact = float(analytic.free_energy(Scene("P1", tilted=True), p1, s0))
    rows = []
    for n in (8, 16) if quick else (8, 12, 16, 24, 32):
        fl = dy.simulate(p1, n_hairs=8, seeds=[0], n_segments=n)
        st = jax.tree_util.tree_map(lambda v: v[0], fl.state)
        e = float(ce.energy(st, fl.flooded[0], p1)) / 8
        rows.append(
            {
                "N": n,
                "s0": float(st.b[0]),
                "s0_err": float(st.b[0]) - s0,
                "E_per_hair": e,
                "E_err": e - f_exact,
                "uniform": bool(np.all(np.asarray(st.a) == 1.0)),
            }
        )
    return {"s0_exact": s0, "F_exact": f_exact, "rows": rows}


# ---------------------------------------------------------------- contact mobility


def bench_mobility(quick):
    m, n, nseeds = (16, 8, 16) if quick else (32, 12, 32)
    seeds = list(range(nseeds))
    rows = []
    for mu in (0.1, 1.0, 10.0):
        p = _params(90.0, 0.98, 2.0, 0.0, nseeds)
        fl = dy.relax(dy.start(_states(seeds, m, n, 1e-3)), p, mu)
        s = dy.summary(fl, p, seeds)["summary"]
        rows.append({"contact_mobility": mu, **s})
    return {"hairs": m, "segments": n, "seeds": nseeds, "rows": rows}


# ---------------------------------------------------------------- probability map


def _map_point(theta, omega, noise, m, n, nseeds, base_seed):
    seeds = list(range(nseeds))
    p = _params(theta, 0.98, 2.0, omega, nseeds)
    fl = dy.relax(dy.start(_states(seeds, m, n, noise, base_seed)), p)
    return dy.summary(fl, p, seeds)["summary"]


def bench_map(quick):
    m, n = 16, 8
    nseeds = 64
    # the crossover expected where the tilt's Gibbs asymmetry (sin Omega) meets the noise's
    # tip angles (eps rad): Omega = 0.1, 0.3, 1, 3, 10 deg = 0.0017 .. 0.17 rad
    tilts = (0.0, 1.0, 5.0) if quick else (0.0, 0.1, 0.3, 1.0, 3.0, 10.0)
    noises = (1e-3, 3e-2) if quick else (1e-3, 1e-2, 1e-1)
    t0 = time.perf_counter()
    grid = []
    for om in tilts:
        for eps in noises:
            tp = time.perf_counter()
            s = _map_point(90.0, om, eps, m, n, nseeds, 0)
            grid.append({"omega_deg": om, "noise": eps, **s, "wall_s": time.perf_counter() - tp})
            print(json.dumps({"map_point": grid[-1]}), flush=True)
    thetas = (89.0, 90.0, 91.0) if quick else (88.0, 90.0, 92.0)
    slice_tilts = (0.0, 1.0) if quick else (0.0, 1.0)
    theta_slice = []
    for th in thetas:
        for om in slice_tilts:
            s = _map_point(th, om, 1e-3, m, n, nseeds, 1)
            theta_slice.append({"theta_deg": th, "omega_deg": om, "noise": 1e-3, **s})
            print(json.dumps({"theta_point": theta_slice[-1]}), flush=True)
    out = {
        "hairs": m,
        "segments": n,
        "seeds_per_point": nseeds,
        "w": 0.98,
        "D": 2.0,
        "grid": grid,
        "theta_slice": theta_slice,
        "wall_s": time.perf_counter() - t0,
    }
    _plot_map(out, tilts, noises)
    return out


def _plot_map(out, tilts, noises):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pu = np.array(
        [
            [
                next(
                    g["fraction_uniform_P1"]
                    for g in out["grid"]
                    if g["omega_deg"] == om and g["noise"] == eps
                )
                for om in tilts
            ]
            for eps in noises
        ]
    )
    fig, ax = plt.subplots(figsize=(6, 3.6))
    im = ax.imshow(pu, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis")
    ax.set_xticks(range(len(tilts)), [f"{t:g}" for t in tilts])
    ax.set_yticks(range(len(noises)), [f"{e:g}" for e in noises])
    for i in range(len(noises)):
        for j in range(len(tilts)):
            ax.text(
                j,
                i,
                f"{pu[i, j]:.2f}",
                ha="center",
                va="center",
                fontsize=7,
                color="w" if pu[i, j] < 0.5 else "k",
            )
    ax.set_xlabel("root tilt Omega [deg]")
    ax.set_ylabel("initial noise eps [rad]")
    ax.set_title(
        f"P(uniform P1) from F, theta = 90 deg, w = 0.98, D/L = 2, "
        f"M = {out['hairs']}, {out['seeds_per_point']} seeds",
        fontsize=8,
    )
    fig.colorbar(im, ax=ax)
    fig.savefig(HERE / "dynamics_map.png", dpi=130, bbox_inches="tight")
    plt.close(fig)


SECTIONS = {
    "explicit": bench_explicit,
    "converge": bench_converge,
    "mobility": bench_mobility,
    "map": bench_map,
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default=",".join(SECTIONS))
    ap.add_argument("--results", default=None, help="JSON file to update (default beside)")
    args = ap.parse_args()
    path = HERE / ("dynamics_results_quick.json" if args.quick else "dynamics_results.json")
    path = Path(args.results) if args.results else path
    results = json.loads(path.read_text()) if path.exists() else {}
    results["load"] = os.getloadavg()
    for name in args.only.split(","):
        t0 = time.perf_counter()
        res = SECTIONS[name](args.quick)
        res["section_wall_s"] = time.perf_counter() - t0
        results[name] = res
        print(json.dumps({name: res}), flush=True)
        path.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
