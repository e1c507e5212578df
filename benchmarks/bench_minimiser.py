"""Benchmark of the batched minimiser (jaxhair.minimise) against per-point and batched baselines.

Everything is measured side by side in one run, in float64 (enabled here, never by the
library). Sections:

1. speed: P1, N = 64 segments per hair, random theta in [60, 120] deg, w in [0.3, 3], D = 2,
   gradient norm 1e-9, all methods from the same start (straight hair at s0 = 0.5) on the same
   energy. Baseline: a loop of scipy.optimize.minimize(method="L-BFGS-B") calling a jitted JAX
   value_and_grad. Also optax.lbfgs and jaxopt.LBFGS under vmap, and our own solver without
   the work queue (one vmapped while loop).
2. iterations, evaluations, time and compile time against N = 8 .. 512.
3. energy error against wall time per point across N, with and without Richardson
   extrapolation, against the exact solution of the analytic core (table + PNG).

Usage:  python benchmarks/bench_minimiser.py [--quick] [--out DIR]
``--quick`` runs 512 points, skips the jaxopt baseline (~100 s of compilation) and section 3
(under 3 minutes); its last line is ``speedup_vs_scipy: X``, X the per-point time ratio
scipy / jaxhair measured in that run. Both sides run with synchronous CPU dispatch (jaxhair's
process setting; ``--async-dispatch`` for JAX's default) and the line before it prints the
load and the per-evaluation costs of both sides. The Newton solver (jaxhair.newton) is timed
beside the L-BFGS one on the same points, starts and tolerance. Only the full run writes
``results.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)
# Both sides run with jaxhair's process settings (jaxhair.runtime.configure: synchronous CPU
# dispatch, as the command line and the tests use). With JAX's default asynchronous dispatch
# every one of the baseline's ~22 evaluations per point is a hand-off to XLA's dispatch thread
# and back: measured 92 us per jitted call against 22 us synchronous on a quiet machine, and
# the hand-off waits for the scheduler whenever another process holds a core (RESULTS.md).
# ``--async-dispatch`` reproduces the old, handicapped baseline. Read when the CPU client
# starts: must precede any JAX work.
ASYNC_DISPATCH = "--async-dispatch" in sys.argv
if not ASYNC_DISPATCH:
    jax.config.update("jax_cpu_enable_async_dispatch", False)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from jaxhair import discrete as dd  # noqa: E402
from jaxhair import extrapolate as ex  # noqa: E402
from jaxhair import minimise as mm  # noqa: E402
from jaxhair import newton as nw  # noqa: E402
from jaxhair.params import HairParams, Scene  # noqa: E402

try:
    import jaxopt  # noqa: E402
except ImportError:  # optional baseline
    jaxopt = None

DEG = math.pi / 180.0
GTOL = 1e-9
SCENE = Scene("P1")


def log(*a):
    print(*a, flush=True)


def environment():
    def run(cmd):
        try:
            return subprocess.run(cmd, capture_output=True, text=True, check=False).stdout
        except OSError:
            return ""

    model = [
        ln.split(":", 1)[1].strip() for ln in run(["lscpu"]).splitlines() if "Model name" in ln
    ]
    versions = {
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jax.lib.__version__ if hasattr(jax.lib, "__version__") else "",
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "optax": optax.__version__,
    }
    try:
        from importlib.metadata import version

        versions["jaxlib"] = version("jaxlib")
        if jaxopt is not None:
            versions["jaxopt"] = version("jaxopt")
    except Exception:  # noqa: BLE001 - metadata is best effort
        pass
    return {
        "command": " ".join([os.path.basename(sys.executable)] + sys.argv),
        "nproc": os.cpu_count(),
        "cpu": model[0] if model else platform.processor(),
        "load_average_at_start": os.getloadavg(),
        "versions": versions,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }


def random_points(n, seed=0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(60.0, 120.0, n) * DEG
    w = rng.uniform(0.3, 3.0, n)
    return HairParams(
        theta=jnp.asarray(theta),
        w=jnp.asarray(w),
        D=jnp.full(n, 2.0),
        omega=jnp.zeros(n),
        a_over_dy=jnp.zeros(n),
    )


def starts(params, mesh, s0=0.5):
    return jax.vmap(lambda p: dd.initial_guess(SCENE, p, mesh, s0))(params)


def take(params, idx):
    return jax.tree.map(lambda a: a[idx], params)


def timed(fn, repeats, stats=None):
    """(result, median wall seconds) over ``repeats`` calls after one warm-up call; wall and
    process-CPU times of every call are appended to ``stats`` if given."""
    out = jax.block_until_ready(fn())
    ts = []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
        if stats is not None:
            stats["wall"].append(ts[-1])
            stats["cpu"].append(time.process_time() - c)
    return out, float(np.median(ts))


# ---------------------------------------------------------------- baselines


def energy_flat(mesh):
    def e(y, pv):
        p = HairParams(theta=pv[0], w=pv[1], D=pv[2], omega=pv[3], a_over_dy=pv[4])
        return dd.energy(SCENE, p, mesh, y)

    return e


def scipy_loop(params, mesh, y0):
    """scipy L-BFGS-B per point on a jitted value_and_grad (flat parameter vector: the cheapest
    call we found, ~70 us per evaluation). gtol is scipy's projected-gradient inf-norm (looser
    than our 2-norm, in scipy's favour); ftol = 0 so that only gtol (or a line-search failure
    at rounding level) stops it."""
    vg = jax.jit(jax.value_and_grad(energy_flat(mesh)))
    pv = np.stack(
        [np.asarray(a) for a in (params.theta, params.w, params.D, params.omega, params.a_over_dy)],
        1,
    )
    y0 = np.asarray(y0)

    def fun(y, p):
        f, g = vg(y, p)
        return float(f), np.asarray(g)

    fun(y0[0], pv[0])  # compile
    out = {
        "energy": [],
        "grad_norm": [],
        "nit": [],
        "nfev": [],
        "s0": [],
        "message": {},
        "point_seconds": [],
    }
    t, c = time.perf_counter(), time.process_time()
    for i in range(len(pv)):
        tp = time.perf_counter()
        r = minimize(
            fun,
            y0[i],
            args=(pv[i],),
            jac=True,
            method="L-BFGS-B",
            options={"gtol": GTOL, "ftol": 0.0, "maxiter": 5000, "maxcor": 10},
        )
        out["point_seconds"].append(time.perf_counter() - tp)
        out["energy"].append(r.fun)
        out["grad_norm"].append(float(np.linalg.norm(r.jac)))
        out["nit"].append(r.nit)
        out["nfev"].append(r.nfev)
        out["s0"].append(math.sin(r.x[0]) ** 2)
        msg = str(r.message).split(":")[0]
        out["message"][msg] = out["message"].get(msg, 0) + 1
    out["seconds"] = time.perf_counter() - t
    out["cpu_seconds"] = time.process_time() - c
    return out


def optax_batch(params, mesh, y0, maxiter=500):
    """optax.lbfgs (zoom line search) under vmap, stopped at |g| <= 1e-9 or maxiter."""
    e = energy_flat(mesh)
    opt = optax.lbfgs(memory_size=10)

    def one(y, pv):
        f = lambda yy: e(yy, pv)  # noqa: E731
        vg = optax.value_and_grad_from_state(f)

        def body(c):
            y, st, k = c
            val, g = vg(y, state=st)
            upd, st = opt.update(g, st, y, value=val, grad=g, value_fn=f)
            return optax.apply_updates(y, upd), st, k + 1

        def cond(c):
            _, st, k = c
            g = optax.tree_utils.tree_get(st, "grad")
            return (k == 0) | ((k < maxiter) & (jnp.linalg.norm(g) > GTOL))

        y, st, k = jax.lax.while_loop(cond, body, (y, opt.init(y), 0))
        return f(y), jnp.linalg.norm(jax.grad(f)(y)), k

    pv = jnp.stack([params.theta, params.w, params.D, params.omega, params.a_over_dy], 1)
    return jax.jit(jax.vmap(one)), (y0, pv)


def jaxopt_batch(params, mesh, y0, maxiter=500):
    """jaxopt.LBFGS (zoom line search, the package is no longer maintained) under vmap."""
    e = energy_flat(mesh)
    solver = jaxopt.LBFGS(fun=e, tol=GTOL, maxiter=maxiter, history_size=10)

    def one(y, pv):
        r = solver.run(y, pv)
        return e(r.params, pv), jnp.linalg.norm(jax.grad(e)(r.params, pv)), r.state.iter_num

    pv = jnp.stack([params.theta, params.w, params.D, params.omega, params.a_over_dy], 1)
    return jax.jit(jax.vmap(one)), (y0, pv)


# ---------------------------------------------------------------- sections


def solver_stats(r, seconds, n_points):
    """The per-solver columns of the speed section from a MinimiseResult and its wall time."""
    return {
        "per_point_us": seconds / n_points * 1e6,
        "converged": float(np.mean(np.asarray(r.converged))),
        "max_grad_norm": float(np.max(np.asarray(r.grad_norm))),
        "evals_mean": float(np.mean(np.asarray(r.evaluations))),
        "evals_max": int(np.max(np.asarray(r.evaluations))),
        "iters_mean": float(np.mean(np.asarray(r.iterations))),
        "states": mm.summary(r),
    }


def section_speed(n_points, n_baseline, repeats, batched_baselines=("optax", "jaxopt")):
    mesh = dd.mesh(64)
    params = random_points(n_points)
    y0 = starts(params, mesh)
    opts = mm.SolverOptions(gtol=GTOL)
    res = {"n_points": n_points, "N": 64}

    first = mm.minimise(SCENE, params, mesh, y0, options=opts)
    res["compile_seconds"] = float(first.compile_time)
    stats = {"wall": [], "cpu": []}
    ours, t_ours = timed(lambda: mm.minimise(SCENE, params, mesh, y0, options=opts), repeats, stats)
    res["jaxhair"] = {"seconds": t_ours, **solver_stats(ours, t_ours, n_points)}
    log(
        f"[speed] jaxhair (work queue): {t_ours / n_points * 1e6:.1f} us/point, "
        f"compile {res['compile_seconds']:.2f} s; {mm.summary(ours)}"
    )

    plain = jax.jit(lambda p, y: mm.solve_batch_plain(SCENE, p, mesh, y, opts))
    rp, t_plain = timed(lambda: plain(params, y0), repeats)
    res["jaxhair_plain_vmap"] = {
        "per_point_us": t_plain / n_points * 1e6,
        "evals_max": int(np.max(np.asarray(rp.evaluations))),
    }
    log(f"[speed] jaxhair, one vmapped while loop: {t_plain / n_points * 1e6:.1f} us/point")

    nopts = nw.NewtonOptions(gtol=GTOL)
    first_n = nw.minimise_newton(SCENE, params, mesh, y0, options=nopts)
    newton, t_newton = timed(
        lambda: nw.minimise_newton(SCENE, params, mesh, y0, options=nopts), repeats
    )
    same = np.asarray((newton.state == ours.state) & newton.converged & ours.converged)
    res["newton"] = {
        **solver_stats(newton, t_newton, n_points),
        "compile_seconds": float(first_n.compile_time),
        "same_state_as_lbfgs": float(np.mean(same)),
        "same_state_max_energy_diff": float(
            np.max(np.abs(np.asarray(newton.energy - ours.energy))[same])
        ),
        "same_state_max_s0_diff": float(np.max(np.abs(np.asarray(newton.s0 - ours.s0))[same])),
    }
    res["newton"]["per_eval_us"] = res["newton"]["per_point_us"] / res["newton"]["evals_mean"]
    log(
        f"[speed] jaxhair Newton (structured Hessian): {t_newton / n_points * 1e6:.1f} us/point, "
        f"evaluations mean {res['newton']['evals_mean']:.1f} max {res['newton']['evals_max']}, "
        f"compile {res['newton']['compile_seconds']:.2f} s; {mm.summary(newton)}; same state "
        f"as L-BFGS {res['newton']['same_state_as_lbfgs']:.3f} (there |dE| <= "
        f"{res['newton']['same_state_max_energy_diff']:.1e}, |ds0| <= "
        f"{res['newton']['same_state_max_s0_diff']:.1e})"
    )

    load_before = os.getloadavg()
    sc = scipy_loop(params, mesh, y0)
    t_sc = sc["seconds"]
    load_after = os.getloadavg()
    # the same solver again after the baseline: the reported time is the mean of both medians
    _, t_again = timed(lambda: mm.minimise(SCENE, params, mesh, y0, options=opts), repeats, stats)
    res["jaxhair"]["per_point_us_before_scipy"] = t_ours / n_points * 1e6
    res["jaxhair"]["per_point_us_after_scipy"] = t_again / n_points * 1e6
    t_ours = 0.5 * (t_ours + t_again)
    res["jaxhair"]["seconds"] = t_ours
    res["jaxhair"]["per_point_us"] = t_ours / n_points * 1e6
    res["jaxhair"]["per_point_us_min"] = min(stats["wall"]) / n_points * 1e6
    res["jaxhair"]["per_point_cpu_us"] = float(np.median(stats["cpu"])) / n_points * 1e6
    # Per-evaluation cost of the baseline varies 10x with machine load (each of its ~20
    # evaluations per point is a separate dispatch). Best case: every evaluation at the 5th
    # percentile of the observed per-point cost per evaluation.
    per_eval = np.array(sc["point_seconds"]) / np.array(sc["nfev"])
    best_case = float(np.percentile(per_eval, 5) * np.mean(sc["nfev"]))
    e_ours = np.asarray(ours.energy)
    same = np.abs(np.array(sc["energy"]) - e_ours) < 1e-8
    res["scipy"] = {
        "per_point_us": t_sc / n_points * 1e6,
        "nit_mean": float(np.mean(sc["nit"])),
        "nfev_mean": float(np.mean(sc["nfev"])),
        "frac_grad2_below_gtol": float(np.mean(np.array(sc["grad_norm"]) <= GTOL)),
        "max_grad_norm": float(np.max(sc["grad_norm"])),
        "messages": sc["message"],
        "per_point_us_best_case": best_case * 1e6,
        "per_point_cpu_us": sc["cpu_seconds"] / n_points * 1e6,
        "per_eval_us_median": float(np.median(per_eval) * 1e6),
        "per_eval_us_p5": float(np.percentile(per_eval, 5) * 1e6),
        "load_average_before": load_before,
        "load_average_after": load_after,
        "same_minimum_as_jaxhair": float(np.mean(same)),
        "lower_energy_than_jaxhair": float(np.mean(np.array(sc["energy"]) < e_ours - 1e-8)),
    }
    log(
        f"[speed] scipy L-BFGS-B loop: {t_sc / n_points * 1e6:.1f} us/point; "
        f"{res['scipy']['frac_grad2_below_gtol']:.3f} reach |g|_2 <= 1e-9; "
        f"same minimum as jaxhair for {res['scipy']['same_minimum_as_jaxhair']:.3f}"
    )

    sub = np.arange(n_baseline)
    ps, ys = take(params, sub), y0[sub]
    for name, make in (("optax_lbfgs_vmap", optax_batch), ("jaxopt_lbfgs_vmap", jaxopt_batch)):
        if name.split("_")[0] not in batched_baselines or (name[:6] == "jaxopt" and not jaxopt):
            continue
        f, args = make(ps, mesh, ys)
        t = time.perf_counter()
        jax.block_until_ready(f(*args))
        comp = time.perf_counter() - t
        (fe, gn, its), tb = timed(lambda f=f, args=args: f(*args), 1)
        res[name] = {
            "n_points": n_baseline,
            "per_point_us": tb / n_baseline * 1e6,
            "compile_plus_first_run_seconds": comp,
            "frac_grad_below_gtol": float(np.mean(np.asarray(gn) <= GTOL)),
            "iters_mean": float(np.mean(np.asarray(its))),
            "iters_max": int(np.max(np.asarray(its))),
        }
        log(
            f"[speed] {name} ({n_baseline} points): {tb / n_baseline * 1e6:.1f} us/point, "
            f"{res[name]['frac_grad_below_gtol']:.3f} converged, iters mean "
            f"{res[name]['iters_mean']:.1f} max {res[name]['iters_max']}"
        )
    res["speedup_vs_scipy"] = res["scipy"]["per_point_us"] / res["jaxhair"]["per_point_us"]
    res["newton_speedup_vs_scipy"] = res["scipy"]["per_point_us"] / res["newton"]["per_point_us"]
    res["jaxhair"]["per_eval_us"] = res["jaxhair"]["per_point_us"] / res["jaxhair"]["evals_mean"]
    res["async_dispatch"] = ASYNC_DISPATCH
    # typical: the baseline's median cost per evaluation (robust to scheduling stalls, which
    # dominate its mean under load) times its mean number of evaluations
    typical = float(np.median(per_eval) * np.mean(sc["nfev"]))
    res["scipy"]["per_point_us_typical"] = typical * 1e6
    res["speedup_vs_scipy_typical"] = typical * 1e6 / res["jaxhair"]["per_point_us"]
    # stricter: the baseline's best-case evaluation cost against our fastest repeat
    res["speedup_vs_scipy_best_case"] = best_case * 1e6 / res["jaxhair"]["per_point_us_min"]
    res["speedup_vs_scipy_cpu"] = (
        res["scipy"]["per_point_cpu_us"] / res["jaxhair"]["per_point_cpu_us"]
    )
    log(
        f"[speed] speedup per point: {res['speedup_vs_scipy']:.1f} measured (wall); "
        f"{res['speedup_vs_scipy_cpu']:.1f} in process CPU time; "
        f"{res['speedup_vs_scipy_typical']:.1f} at the baseline's median cost per evaluation; "
        f"{res['speedup_vs_scipy_best_case']:.1f} best case (baseline at its 5th-percentile "
        f"cost of {res['scipy']['per_eval_us_p5']:.0f} us/evaluation, median "
        f"{res['scipy']['per_eval_us_median']:.0f}, against our fastest repeat, "
        f"{res['jaxhair']['per_point_us_min']:.1f} us/point); load average "
        f"{load_before[0]:.1f} -> {load_after[0]:.1f}"
    )
    log(
        f"[speed] per evaluation: scipy loop {res['scipy']['per_eval_us_median']:.0f} us (one "
        f"point a call), jaxhair L-BFGS {res['jaxhair']['per_eval_us']:.2f} us and Newton "
        f"{res['newton']['per_eval_us']:.2f} us per point (batched); Newton's speedup "
        f"{res['newton_speedup_vs_scipy']:.1f}; async dispatch {res['async_dispatch']}; load "
        f"average {load_before[0]:.2f} -> {load_after[0]:.2f} (1-minute, {os.cpu_count()} cores)"
    )
    return res


def section_iterations(n_points, ns):
    params = random_points(n_points, seed=1)
    rows = []
    for n in ns:
        mesh = dd.mesh(n)
        y0 = starts(params, mesh)
        r = mm.minimise(SCENE, params, mesh, y0)
        comp = float(r.compile_time)
        r, t = timed(lambda mesh=mesh, y0=y0: mm.minimise(SCENE, params, mesh, y0), 2)
        it = np.asarray(r.iterations)
        ev = np.asarray(r.evaluations)
        nw.minimise_newton(SCENE, params, mesh, y0)
        rn, tn = timed(lambda mesh=mesh, y0=y0: nw.minimise_newton(SCENE, params, mesh, y0), 2)
        evn = np.asarray(rn.evaluations)
        rows.append(
            {
                "N": n,
                "iters_median": float(np.median(it)),
                "iters_mean": float(it.mean()),
                "iters_p90": float(np.percentile(it, 90)),
                "iters_max": int(it.max()),
                "evals_mean": float(ev.mean()),
                "per_point_us": t / n_points * 1e6,
                "compile_seconds": comp,
                "converged": float(np.mean(np.asarray(r.converged))),
                "newton_evals_mean": float(evn.mean()),
                "newton_evals_max": int(evn.max()),
                "newton_per_point_us": tn / n_points * 1e6,
                "newton_converged": float(np.mean(np.asarray(rn.converged))),
            }
        )
        log(
            f"[iterations] N={n:4d} Newton: evaluations mean {evn.mean():.1f} max {evn.max()}; "
            f"{tn / n_points * 1e6:.0f} us/point; converged {rows[-1]['newton_converged']:.3f}"
        )
        log(
            f"[iterations] N={n:4d}: iterations median {rows[-1]['iters_median']:.0f} mean "
            f"{rows[-1]['iters_mean']:.1f} p90 {rows[-1]['iters_p90']:.0f} max "
            f"{rows[-1]['iters_max']}; {rows[-1]['per_point_us']:.0f} us/point; compile "
            f"{comp:.2f} s; converged {rows[-1]['converged']:.3f}"
        )
    return rows


def section_error_vs_time(n_points, ns, out_dir):
    from jaxhair import analytic as an

    # points with an interior P1 minimum: found at N = 256 from the default start
    params = random_points(4 * n_points, seed=2)
    fine = mm.minimise(SCENE, params, dd.mesh(256))
    keep = np.flatnonzero(np.asarray(fine.state) == mm.STATE_P1)[:n_points]
    params = take(params, keep)
    s0_guess = np.asarray(fine.s0)[keep]
    eq = an.equilibria(SCENE, params)
    s0s = np.asarray(eq.s0)
    k = np.nanargmin(np.where(np.asarray(eq.valid), np.abs(s0s - s0_guess[:, None]), np.inf), 1)
    exact = np.asarray(eq.energy)[np.arange(len(keep)), k]
    ok = np.abs(s0s[np.arange(len(keep)), k] - s0_guess) < 1e-3
    rows = []
    for n in ns:
        for levels, extra in ((1, False), (2, True), (3, True)):
            if n // 2 ** (levels - 1) < 4:
                continue
            kwargs = dict(levels=levels, extrapolate=extra, s0=s0_guess)
            ex.solve(SCENE, params, n, **kwargs)  # compile
            ts, r = [], None
            for _ in range(3):
                r = ex.solve(SCENE, params, n, **kwargs)
                ts.append(r.wall_time)
            err = np.abs(np.asarray(r.energy) - exact)[ok]
            est = np.asarray(r.energy_error)[ok]
            rows.append(
                {
                    "N": n,
                    "levels": levels,
                    "extrapolated": extra,
                    "per_point_us": float(np.median(ts)) / len(keep) * 1e6,
                    "err_median": float(np.median(err)),
                    "err_max": float(np.max(err)),
                    "estimate_median": float(np.nanmedian(est)) if levels > 1 else None,
                    "converged": float(np.mean(np.asarray(r.converged))),
                }
            )
            log(
                f"[error] N={n:4d} levels={levels}: {rows[-1]['per_point_us']:8.1f} us/point, "
                f"|E - E_exact| median {rows[-1]['err_median']:.2e} max "
                f"{rows[-1]['err_max']:.2e}"
            )
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 4.6))
        for levels, style, label in (
            (1, "o-", "plain (one mesh)"),
            (2, "s-", "Richardson, 2 levels (N/2, N)"),
            (3, "^-", "Richardson, 3 levels (N/4, N/2, N)"),
        ):
            sel = [r for r in rows if r["levels"] == levels]
            ax.loglog(
                [r["per_point_us"] for r in sel], [r["err_median"] for r in sel], style, label=label
            )
            for r in sel:
                ax.annotate(
                    f"N={r['N']}",
                    (r["per_point_us"], r["err_median"]),
                    fontsize=7,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
        ax.set_xlabel(f"wall time per point [us] (batch of {len(keep)}, compile excluded)")
        ax.set_ylabel("median |E - E_exact| [gamma L]")
        ax.set_title("P1, D = 2: energy error vs run time")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = os.path.join(out_dir, "error_vs_time.png")
        fig.savefig(path, dpi=120)
        log(f"[error] plot written to {path}")
    except ImportError:  # pragma: no cover
        log("[error] matplotlib missing: no plot")
    return {"n_points": int(len(keep)), "n_valid_exact": int(ok.sum()), "rows": rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="512 points, no error section")
    ap.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)))
    ap.add_argument(
        "--async-dispatch",
        action="store_true",
        help="leave JAX's asynchronous CPU dispatch on (the old, slower baseline calls)",
    )
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    env = environment()
    log("[env]", json.dumps(env))
    if args.quick:
        # jaxopt alone compiles for ~100 s (RESULTS.md): it runs in the full benchmark only
        speed = section_speed(512, 128, repeats=3, batched_baselines=("optax",))
        iters = section_iterations(128, (8, 32, 128, 512))
        report = {"env": env, "speed": speed, "iterations": iters}
    else:
        speed = section_speed(4096, 512, repeats=3)
        iters = section_iterations(512, (8, 16, 32, 64, 128, 256, 512))
        err = section_error_vs_time(256, (8, 16, 32, 64, 128, 256), args.out)
        report = {"env": env, "speed": speed, "iterations": iters, "error_vs_time": err}
        name = "results_async.json" if args.async_dispatch else "results.json"
        with open(os.path.join(args.out, name), "w") as fh:
            json.dump(report, fh, indent=1)
    log(f"[total] {time.perf_counter() - t0:.1f} s")
    log(f"speedup_vs_scipy: {speed['speedup_vs_scipy']:.1f}")


if __name__ == "__main__":
    main()
