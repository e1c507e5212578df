"""The ``jaxhair`` command: reproduce the paper's figures, boundaries and single points.

Angles are degrees on the command line (radians in the Python API). Bad input exits with status 2
and one line naming the parameter and its allowed range, before anything is computed or written.
The command runs in float64 (it is an application, so it sets the flag; the library never does).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

__all__ = [
    "DEG",
    "check_args",
    "cmd_boundaries",
    "cmd_drop",
    "cmd_hysteresis",
    "cmd_phase",
    "cmd_point",
    "cmd_reproduce",
    "cmd_shape",
    "main",
]

DEG = math.pi / 180.0


class _InputError(Exception):
    pass


def _require(name, value, lo, hi, allowed, *, lo_open=True, hi_open=True):
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo)
    ok = ok and (value < hi if hi_open else value <= hi)
    if not ok:
        raise _InputError(f"{name} = {value!r} is outside the allowed range {allowed}")


def _check_common(args):
    if getattr(args, "D", None) is not None:
        _require("--D", args.D, 0.0, math.inf, "(0, inf)")
    if getattr(args, "omega", None) is not None:
        _require("--omega", args.omega, -90.0, 90.0, "(-90, 90) deg")
    if getattr(args, "theta", None) is not None:
        _require("--theta", args.theta, 0.0, 180.0, "(0, 180) deg")
    if getattr(args, "w", None) is not None:
        _require("--w", args.w, 0.0, math.inf, "(0, inf)")
    if getattr(args, "a_over_dy", None) is not None:
        _require("--a-over-dy", args.a_over_dy, 0.0, 0.5, "(0, 0.5]", hi_open=False)
    if getattr(args, "state", None) == "P2" and getattr(args, "omega", 0.0):
        raise _InputError("--omega must be 0 for --state P2 (the doublet needs vertical roots)")
    pressure = getattr(args, "pressure", None)
    if pressure is not None:
        lim = 2.0 / args.D
        _require("--pressure", pressure, -lim, lim, f"({-lim:.6g}, {lim:.6g}) (|P| D / 2 < 1)")
        point = getattr(args, "func", None) is cmd_point
        if pressure != 0.0 and getattr(args, "state", None) == "P2" and not point:
            raise _InputError(
                "--pressure must be 0 for --state P2 here (the doublet under pressure: "
                "`jaxhair point --state P2 --pressure P`; maps and shapes: P1 and F only)"
            )


def _setup_jax():
    import jax

    from jaxhair import runtime

    jax.config.update("jax_enable_x64", True)
    runtime.configure()  # persistent compile cache, synchronous CPU dispatch


def _pressure_lines(args, out):
    """Laplace-pressure additions to a boundaries answer (jaxhair.laplace): ``buckling_w``
    (Omega = 0, else None), the ``"F->P (tip depinning)"`` curve [[theta_deg, w], ...] and the
    critical point under pressure (P1 in 2D: its w from the discrete singlet,
    jaxhair.chain.pressure_critical_point, its theta on the depinning line there)."""
    import numpy as np

    from jaxhair import laplace, stored

    P, D, om = args.pressure, args.D, args.omega * DEG
    ws = np.linspace(args.w_max / 200, args.w_max, 200)
    th = stored.f_lines(ws, P, D, om)["depinning_theta"] / DEG
    ok = np.isfinite(th)
    out["pressure"] = P
    out["buckling_w"] = _num(laplace.buckling_w(P, D)) if args.omega == 0.0 else None
    out["curves"]["F->P (tip depinning)"] = np.stack([th[ok], ws[ok]], 1).tolist()
    # the sag transition: the F arc reaches the substrate once the (buckled) tips sink below
    # its sag: the first w where it does (a log grid up to 100 w_max, then a fine grid in the
    # bracket: ~2e-5 relative; 0 if F floods at every w, None if at none)
    wf = np.geomspace(1e-3, 100.0 * args.w_max, 1025)
    w_sag = None
    for _ in range(2):
        floods = stored.f_lines(wf, P, D, om)["floods"]
        if not floods.any():
            break
        i = int(np.argmax(floods))
        if i == 0:  # floods at every w: straight hairs already do (P above sag_pressure)
            w_sag = 0.0
            break
        w_sag = _num(wf[i])
        wf = np.linspace(wf[max(i - 1, 0)], wf[i], 1025)
    out["F->C (sag)"] = {
        "sag_pressure_straight": _num(laplace.sag_pressure(D, om)),
        "floods_from_w": w_sag,
    }
    crit = "the critical point is the zero-pressure one"
    if out.get("critical_point") and args.state == "P1" and not args.three_d:
        cp = stored.pressure_critical_point(P, D, om)
        ok = cp.found and cp.pinned
        out["critical_point"] = {
            "theta_deg": _num(cp.theta / DEG) if ok else None,
            "w": _num(cp.w) if ok else None,
            "source": "discrete singlet under pressure (jaxhair.chain.pressure_critical_point, "
            "N = 32, extrapolated to s0 -> 1)",
        }
        if not ok:
            out["critical_point"]["reason"] = (
                "no critical point: the F tip is depinned on the face the interface leaves "
                "(Omega < 0)"
                if cp.found
                else "the fold was not bracketed at s0 -> 1"
            )
        crit = "the critical point is computed at this pressure"
    elif out.get("critical_point"):
        theta_c = float(laplace.critical_theta(P, D, om)) / DEG
        out["critical_point"] = {**out["critical_point"], "theta_deg": theta_c}
        crit = (
            "the critical point's theta is moved to 90 + beta + Omega, its w is the "
            "zero-pressure one"
        )
    out["note"] = (
        f"curves other than 'F->P (tip depinning)' are the zero-pressure analytic ones; {crit}"
    )


def cmd_boundaries(args):
    """`jaxhair boundaries`: the phase boundaries as JSON (or a summary), under pressure the exact
    F lines."""
    from jaxhair.figures import phase_boundaries

    data = phase_boundaries(
        args.state, args.D, args.omega, args.a_over_dy if args.three_d else None, args.w_max
    )
    out = {
        "critical_point": data["critical_point"],
        "curves": {k: v.tolist() for k, v in data["curves"].items()},
    }
    if args.state == "P1":
        out["cusp"] = data["cusp"]
    if args.pressure != 0.0:
        _pressure_lines(args, out)
    print(json.dumps(out) if args.json else _pretty(out))


def _pretty(out):
    lines = []
    for key in ("critical_point", "cusp", "buckling_w"):
        if key in out:
            lines.append(f"{key}: {out[key]}")
    for name, pts in out["curves"].items():
        lines.append(f"{name}: {len(pts)} points")
    return "\n".join(lines)


def _num(x):
    """A float for JSON, or None where it is not finite (JSON has no NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _apparent(energy, D):
    """``apparent_angle_deg`` and ``apparent_in_range`` of a state block: the large-drop apparent
    angle of the state (jaxhair.apparent: cos theta* = -1 - E/D, E per hair relative to F),
    clamped to 180 deg (the state lies above F) or 0 deg (the liquid spreads) and flagged there."""
    from jaxhair import apparent

    if energy is None:
        return {"apparent_angle_deg": None, "apparent_in_range": False}
    a = apparent.apparent_angle(energy, D)
    return {
        "apparent_angle_deg": _num(a.theta_app / DEG),
        "apparent_in_range": bool(a.in_range),
    }


def _discrete_setup(scene, n_segments):
    """Mesh and solver options of `point`'s discrete block."""
    import dataclasses

    from jaxhair import discrete, minimise

    # under pressure the dry lower part carries the load (psi not linear there): split evenly
    n_lower = n_segments // 2 if scene.pressure else 1
    mesh = discrete.mesh(n_segments, n_lower=n_lower)
    return mesh, dataclasses.replace(minimise.default_options(), hessian_check="none")


def _discrete_point(scene, p, eq, n_segments):
    """Minimise the discrete energy at one point, warm-started from the analytic solution, and
    classify the result (jaxhair.stability: Hessian on the free variables, KKT test at a bound,
    Gibbs pinning).

    Start: the exact shape of the lowest-energy stable analytic equilibrium (pinned ones first),
    so that the minimiser lands on the discrete counterpart of that state; without one, the
    straight hair at s0 = 0.5 (it slides to F or C). ``min_eigenvalue`` is the smallest
    eigenvalue of the Hessian on the free variables (s0, q) [gamma L] (jaxhair.stability).
    """
    import numpy as np

    from jaxhair import stability, stored

    mesh, options = _discrete_setup(scene, n_segments)
    stable = eq.valid & eq.stable
    s0_start, use_exact = 0.5, False
    if stable.any():
        energy = np.where(stable, eq.energy, np.inf)
        energy = np.where(eq.pinned, energy, energy + 1e6)  # pinned ones first
        s0_start, use_exact = float(eq.s0[int(np.argmin(energy))]), True
    cl, _, psi_tip = stored.discrete_point(
        scene, p, mesh, s0_start, exact_start=use_exact, options=options
    )
    return {
        "state": stability.state_name(cl.state),
        "psi_tip_deg": _num(psi_tip / DEG),
        "s0": _num(cl.s0),
        "energy": _num(cl.energy),
        **_apparent(_num(cl.energy), float(p.D)),
        "min_eigenvalue": _num(cl.min_eigenvalue),
        "converged": bool(cl.converged),
        "iterations": int(cl.iterations),
        "metastable": bool(cl.metastable),
        "pinned": bool(cl.pinned),
        "reason": stability.reason_text(cl.reason, cl.failure),
        # where the system is or goes (jaxhair.results.outcome): the state if metastable,
        # C if depinned, the interior state if it leaves a bound, else "none"
        "outcome": stability.state_name(cl.outcome),
        "n_segments": n_segments,
    }


def _f_point(args, p, n_segments):
    """The F state itself (jaxhair.suspended): tips pinned, hairs bent by the tip load under
    pressure; discrete block plus the exact values of jaxhair.laplace."""
    import dataclasses

    from jaxhair import laplace, stability, stored, suspended
    from jaxhair.params import Scene

    scene = Scene("P1", tilted=True, three_d=args.three_d, pressure=args.pressure != 0.0)
    if not scene.pressure:
        p = dataclasses.replace(p, pressure=None)
    f = stored.f_state(scene, p, suspended.f_mesh(n_segments))
    P, D, om = args.pressure, args.D, args.omega * DEG
    return {
        "discrete": {
            "state": "F",
            "outcome": "converged" if bool(f.converged) else "not converged",
            "psi_tip_deg": _num(f.psi_tip / DEG),
            "energy": _num(f.energy),
            **_apparent(_num(f.energy), D),
            "min_eigenvalue": _num(f.min_eigenvalue),
            "kkt_multiplier": _num(f.kkt_multiplier),
            "metastable": bool(f.metastable),
            "pinned": bool(f.pinned),
            "reason": stability.reason_text(f.reason),
            "n_segments": n_segments,
        },
        "exact": {
            "psi_tip_deg": _num(laplace.psi_tip(w=args.w, P=P, D=D, omega=om) / DEG),
            "beta_deg": _num(laplace.beta(P, D) / DEG),
            "buckling_w": _num(laplace.buckling_w(P, D)) if args.omega == 0.0 else None,
            "depinning_theta_deg": _num(
                laplace.depinning_theta(w=args.w, P=P, D=D, omega=om) / DEG
            ),
        },
    }


def _u_point(args, p, n_segments):
    """The unzipped doublet U under pressure (jaxhair.chain.u_stability: a cell of two mirror
    hairs, the lower gap flooded, the tips bridged by an arc; Newton from the exact
    zero-pressure doublet at s0 = 0): where a P2 under pressure goes when its lower gap floods
    or its contacts reach the substrate."""
    from jaxhair import chain, stored

    st, psi_tip, energy = stored.u_state(p, n_segments)
    metastable = bool(st.stable)
    # the bridging arc depinned, or sagging onto the substrate: the pair's tip gap floods too
    collapses = bool(st.converged) and (not float(st.pin_margin) > 0 or bool(st.floods))
    return {
        "state": "U",
        "psi_tip_deg": _num(psi_tip / DEG),
        "energy": _num(energy),
        **_apparent(_num(energy), args.D),
        "min_eigenvalue": _num(st.lam_min),
        "pin_margin_deg": _num(st.pin_margin / DEG),
        "converged": bool(st.converged),
        "metastable": metastable,
        "outcome": "U" if metastable else ("C" if collapses else "none"),
        "reason": chain.verdict(st),
        "n_segments": n_segments,
    }


def cmd_point(args):
    """`jaxhair point`: the exact equilibria and a discrete check at one point, as JSON."""
    import dataclasses
    from concurrent.futures import ThreadPoolExecutor

    import jax.numpy as jnp
    import numpy as np

    from jaxhair import analytic, stored
    from jaxhair.params import HairParams, Scene

    pressure = args.pressure != 0.0
    p = HairParams(
        theta=jnp.asarray(args.theta * DEG),
        w=jnp.asarray(args.w),
        D=jnp.asarray(args.D),
        omega=jnp.asarray(args.omega * DEG),
        a_over_dy=jnp.asarray(args.a_over_dy if args.three_d else 0.0),
        pressure=jnp.asarray(args.pressure) if pressure else None,
    )
    if args.state == "F":
        out = _f_point(args, p, args.n)
        print(json.dumps(out) if args.json else json.dumps(out, indent=2))
        return
    scene = Scene(args.state, tilted=args.omega != 0.0, three_d=args.three_d)
    # under pressure the analytic core has no pressure: its rows only warm-start the minimiser
    # (the doublet keeps vertical, untilted roots)
    tilt = args.state == "P1"
    scene_d = dataclasses.replace(scene, tilted=tilt, pressure=True) if pressure else scene
    # the discrete program does not depend on the exact core's answer (its start is a traced
    # input): it is compiled (or loaded) in a second thread while the exact core runs
    mesh, options = _discrete_setup(scene_d, args.n)
    with ThreadPoolExecutor(max_workers=1) as pool:
        ready = pool.submit(stored.prepare_discrete_point, scene_d, p, mesh, options=options)
        eq = stored.equilibria(scene, p)
        ready.result()
    rows = []
    for i in np.flatnonzero(np.asarray(eq.valid)):
        rows.append(
            {
                "s0": float(eq.s0[i]),
                "alpha_deg": float(eq.alpha[i]) / DEG,
                "psi_tip_deg": float(eq.psi_tip[i]) / DEG,
                "energy": float(eq.energy[i]),
                **_apparent(float(eq.energy[i]), args.D),
                "stable": bool(eq.stable[i]),
                "pinned": bool(eq.pinned[i]),
            }
        )
    found = _discrete_point(scene_d, p, eq, args.n)
    if pressure:
        out = {
            "analytic_zero_pressure": rows,
            "pressure": args.pressure,
            "discrete": found,
            "outcome": found["outcome"],
            "F": _f_point(args, p, args.n),
        }
        if args.state == "P2":
            # a doublet whose lower gap floods (or whose contacts reach the substrate) goes to
            # U, which holds if metastable and collapses to C if its bridging arc depins
            out["U"] = _u_point(args, p, args.n)
            if found["outcome"] == "U":
                out["outcome"] = out["U"]["outcome"]
    else:
        out = {
            "analytic": rows,
            # false (with the reason) where an equilibrium could not be computed: never a
            # silently shorter list
            "analytic_complete": bool(eq.complete),
            "analytic_reason": analytic.equilibria_failure_reason(eq.reason),
            "suspended_metastable": bool(eq.suspended_metastable),
            "discrete": found,
            "outcome": found["outcome"],
        }
    print(json.dumps(out) if args.json else json.dumps(out, indent=2))


def _parse_grid(text):
    try:
        n_theta, n_w = (int(x) for x in text.lower().split("x"))
    except ValueError:
        msg = f"--grid = {text!r} is malformed; expected NTHETAxNW, e.g. 101x101"
        raise _InputError(msg) from None
    for name, n in (("--grid (theta points)", n_theta), ("--grid (w points)", n_w)):
        if not 2 <= n <= 2001:
            raise _InputError(f"{name} = {n} is outside the allowed range [2, 2001]")
    return n_theta, n_w


def cmd_phase(args):
    """`jaxhair phase`: a metastability map with its boundaries, as a PNG and its data."""
    import shutil
    from concurrent.futures import ThreadPoolExecutor

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from jaxhair import minimise, results, stability, sweep
    from jaxhair.figures import phase_boundaries, plot_phase_boundaries, write_figure
    from jaxhair.params import Scene

    n_theta, n_w = args.grid_shape
    scene = Scene(args.state, tilted=args.omega != 0.0, three_d=args.three_d)
    theta_deg = np.linspace(args.theta_min, args.theta_max, n_theta)
    w = np.linspace(args.w_max / n_w, args.w_max, n_w)
    a = args.a_over_dy if args.three_d else 0.0
    stem = Path(str(Path(args.out).with_suffix("")))
    chunks = Path(args.chunks) if args.chunks else stem.parent / f".{stem.name}.chunks"
    # the boundary curves (one stored program: loading and running it take seconds) are solved
    # in a second thread while the sweep runs: XLA releases the GIL, and the two share no state
    pool = ThreadPoolExecutor(max_workers=1)
    future = pool.submit(
        phase_boundaries, args.state, args.D, args.omega, a if args.three_d else None, args.w_max
    )
    try:
        verdict = sweep.sweep(
            scene,
            theta_deg * DEG,
            w,
            args.D,
            args.omega * DEG,
            a,
            discrete=args.discrete,
            n_segments=args.n,
            pressure=args.pressure if args.discrete else 0.0,
            out_dir=chunks,
            chunk=args.chunk,
            progress=not args.quiet,
        )
    except ValueError as err:  # a --chunks directory of another sweep
        print(f"jaxhair: error: --chunks: {err}", file=sys.stderr)
        return 2
    finally:
        pool.shutdown(wait=True)
    curves = future.result()
    if args.pressure != 0.0:  # the F lines under pressure over the zero-pressure map
        extra = {"curves": {}}
        _pressure_lines(args, extra)
        curves["curves"]["F->P (tip depinning)"] = np.asarray(
            extra["curves"].pop("F->P (tip depinning)")
        )
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    # under pressure the discrete verdicts are the map (the exact core has no pressure)
    on_discrete = args.discrete and args.pressure != 0.0
    shade = "discrete_" if on_discrete else ""
    code = verdict[shade + "partial_metastable"] * 1 + verdict[shade + "suspended_metastable"] * 2
    ax.contourf(
        theta_deg,
        w,
        code,
        levels=[-0.5, 0.5, 1.5, 2.5, 3.5],
        colors=["#f4f4f4", "#c6dbef", "#fcbba1", "#d9c2e6"],
        alpha=0.9,
    )
    plot_phase_boundaries(ax, curves)
    if "complete" in verdict and not np.all(verdict["complete"]):  # shape not computable there
        tt, ww = np.meshgrid(theta_deg, w)
        bad = ~np.asarray(verdict["complete"], bool)
        ax.plot(tt[bad], ww[bad], "x", color="k", ms=4, label="analytic incomplete")
    title = f"{args.state} metastability (blue: {args.state}, red: F, purple: both)"
    if on_discrete:
        title += f"\ndiscrete map at P = {args.pressure:g}; lines: P = 0 and F->P at P"
    elif args.pressure != 0.0:
        title += f"\nmap at P = 0; F->P line at P = {args.pressure:g}"
    data = {"theta_deg": theta_deg, "w": w, **verdict, "curves": curves["curves"]}
    keys = ("state", "D", "omega", "three_d", "a_over_dy", "pressure")
    params = {k: getattr(args, k) for k in keys}
    params.update(grid=[n_theta, n_w], theta_min=args.theta_min, theta_max=args.theta_max)
    params.update(w_max=args.w_max, source="analytic verdict grid + analytic boundaries")
    # the "outcome" arrays (and "discrete_outcome") are state codes: where the system is or goes
    params.update(outcome_names={str(c): results.state_name(c) for c in range(8)})
    if on_discrete:
        params.update(
            n_segments=args.n,
            source="discrete verdicts under pressure (jaxhair.sweep, F from jaxhair.suspended), "
            "analytic verdict grid and boundaries at P = 0, F->P line at P (jaxhair.laplace)",
            n_devices=verdict.info["n_devices"],
        )
    elif args.discrete:
        ana = verdict["partial_metastable"]
        dis = verdict["discrete_partial_metastable"]
        tt, ww = np.meshgrid(theta_deg, w)
        only_d, only_a = dis & ~ana, ana & ~dis
        ax.plot(tt[only_d], ww[only_d], "x", color="crimson", ms=4, label="discrete only")
        ax.plot(tt[only_a], ww[only_a], "o", mfc="none", color="navy", ms=4, label="analytic only")
        n_dis = int(np.sum(only_d | only_a))
        title = f"{args.state}: analytic (shaded) vs discrete N = {args.n}: {n_dis} disagree"
        data["disagree"] = only_d | only_a
        params.update(
            n_segments=args.n,
            discrete_starts=list(stability.DEFAULT_STARTS) + [1.0],
            gtol=minimise.default_options().gtol,
            n_devices=verdict.info["n_devices"],
            discrete="jaxhair.stability verdict (minimiser + Hessian), sharded sweep",
        )
        ax.legend(fontsize=6, loc="lower right")
    ax.set_xlim(theta_deg[0], theta_deg[-1])
    ax.set_ylim(0, args.w_max)
    ax.set_title(title, fontsize=9)
    write_figure(fig, stem.parent, stem.name, data, params)
    plt.close(fig)
    if not args.chunks:
        shutil.rmtree(chunks, ignore_errors=True)  # the data now lives in FILE.npz
    if not args.quiet:
        print(f"wrote {stem}.png, {stem}.npz, {stem}.json")


def cmd_shape(args):
    """`jaxhair shape`: the hairs and interface of the equilibria at one point, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxhair.figures import (
        draw_profile_inset,
        hair_profile_points,
        pressure_profile_points,
        write_figure,
    )

    if args.pressure != 0.0 or args.state == "F":
        prof = pressure_profile_points(
            args.state, args.theta * DEG, args.w, args.D, args.omega * DEG, args.pressure
        )
    else:
        prof = hair_profile_points(args.state, args.theta * DEG, args.w, args.D, args.omega * DEG)
    if prof is None:
        print(
            f"jaxhair: no stable, pinned {args.state} equilibrium at theta = {args.theta} deg, "
            f"w = {args.w}, D = {args.D}; nothing written",
            file=sys.stderr,
        )
        return 1
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.axis("off")
    draw_profile_inset(ax, prof, (0, 0, 1, 1))
    stem = Path(str(Path(args.out).with_suffix("")))
    data = {
        "s0": prof["s0"],
        "hairs_x": [h[0] for h in prof["hairs"]],
        "hairs_z": [h[1] for h in prof["hairs"]],
    }
    meta = {"theta_deg": args.theta, "w": args.w, "D": args.D}
    if "state" in prof:  # under pressure: the discrete state reached
        meta.update(pressure=args.pressure, state=prof["state"], metastable=prof["metastable"])
        meta.update(psi_tip_deg=prof["psi_tip"] / DEG)
    write_figure(fig, stem.parent, stem.name, data, meta)
    return 0


def cmd_reproduce(args):
    """`jaxhair reproduce`: the paper's figures and their data (jaxhair.reproduce)."""
    from jaxhair.reproduce import reproduce

    t0 = time.perf_counter()
    written = reproduce(args.out, progress=not args.quiet)
    if not args.quiet:
        print(f"wrote {len(written)} files to {args.out} in {time.perf_counter() - t0:.0f} s")


def cmd_dynamics(args):
    """Overdamped flow from F on a chain of hairs (jaxhair.dynamics); JSON or a text summary."""
    import dataclasses as dc

    import numpy as np

    from jaxhair import dynamics as dy
    from jaxhair.params import HairParams

    p = HairParams(args.theta * DEG, args.w, args.D, args.omega * DEG)
    seeds = list(range(args.seed, args.seed + args.seeds))
    opts = dy.DynamicsOptions()
    t0 = time.perf_counter()
    flow, frames = dy.simulate(
        p,
        n_hairs=args.hairs,
        seeds=seeds,
        n_segments=args.n,
        noise=args.noise,
        base_seed=args.seed,
        times=dy.time_ladder(t_max=args.t_max),
        opts=opts,
        frames=True,
        progress=not args.quiet,
    )
    out = dy.summary(flow, p, seeds, opts)
    out["parameters"] = {
        "theta_deg": args.theta,
        "w": args.w,
        "D": args.D,
        "omega_deg": args.omega,
        "hairs": args.hairs,
        "segments": args.n,
        "noise": args.noise,
        "seed": args.seed,
        "contact_mobility": 1.0,
        "time_unit": "tau (jaxhair.dynamics docstring)",
        "options": dc.asdict(opts),
        "wall_s": time.perf_counter() - t0,
    }
    if args.out:
        from jaxhair import dynamics_plot, figures

        fig = dynamics_plot.plot_final_chains(
            flow,
            p,
            out,
            title=f"theta = {args.theta} deg, w = {args.w}, D = {args.D}, "
            f"Omega = {args.omega} deg, {args.hairs} hairs",
        )
        data = {
            "q": np.asarray(flow.state.q),
            "a": np.asarray(flow.state.a),
            "b": np.asarray(flow.state.b),
            "flooded": np.asarray(flow.flooded),
        }
        figures.write_figure(fig, args.out, "dynamics_final", data, out["parameters"])
        dynamics_plot.write_film(frames, p, Path(args.out) / "film", name="film")
    if args.json:
        print(json.dumps(out))
        return 0
    for r in out["runs"]:
        print(
            f"seed {r['seed']:4d}: P1 {r['fraction_P1']:.2f}  U {r['fraction_U']:.2f}  "
            f"C {r['fraction_C']:.2f}  domains {r['domains']:3d}  uniform_P1 "
            f"{r['uniform_P1']!s:5}  E/M {r['energy_per_hair']:+.5f}  t {r['time']:.0f}  "
            f"converged {r['converged']}"
        )
    s = out["summary"]
    print(
        f"uniform P1 in {s['fraction_uniform_P1']:.2f} of runs; mean fraction P1 "
        f"{s['mean_fraction_P1']:.2f}, U {s['mean_fraction_U']:.2f}; "
        f"{out['parameters']['wall_s']:.0f} s"
    )
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (status 2), as the command's contract promises."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


_UNITS = (
    "Units: angles in degrees, lengths in the hair length L (D = D/L), w = sqrt(gamma/K) L "
    "(gamma Dy in 3D), energies in gamma L per hair (gamma Dy L per cell in 3D), pressure "
    "P = p L / gamma."
)

_HELP = {
    "reproduce": "Write the paper's figures (Fig. 3a-c, 4a-b, 5a-b, 6, 8a-b) and laplace.png on "
    "the default scene D/L = 2, each as PNG with its data (.npz) and parameters (.json).",
    "phase": "Metastability map of the chosen state on a (theta_Y, w) grid from the exact core "
    "(optionally the discrete minimiser's Hessian verdict beside it), with the phase "
    "boundaries solved from their equations; writes a PNG and its data.",
    "shape": "Draw the hairs and the interface of the exact equilibria at one point (theta_Y, w, "
    "D, tilt); writes a PNG and its data.",
    "boundaries": "Phase boundaries of the chosen state solved from their defining equations "
    "(fold P1 -> F, collapse s0 -> 0, depinning, cusp, critical point, U -> C), as curves "
    "theta_Y(w); under --pressure the exact F lines.",
    "point": "Every equilibrium at one point: the exact core's equilibria (s0, contact and tip "
    "angles, energy, stability, Gibbs pinning, the large-drop apparent angle) and a discrete "
    "minimisation with its Hessian verdict; --state F gives the fully suspended state itself.",
    "drop": "One equilibrium 2D drop of liquid area A on a finite row of hairs (beyond the "
    "paper): placed on the tips over K gaps (default: the span whose cap is nearest 90 deg), "
    "relaxed by Newton on the area-constrained energy and by edge jumps; its apparent angles at "
    "both edges, Laplace pressure P (the area's Lagrange multiplier), edge positions, every "
    "hair's and gap's state, energy and metastability. Areas in L^2.",
    "hysteresis": "The quasi-static hysteresis loop of a 2D drop (beyond the paper): placed at "
    "--area-max, shrunk to --area-min and grown back in --steps steps each way; advancing and "
    "receding angles per edge, the hysteresis, and the 2D retention force per unit gamma in "
    "each direction. Areas in L^2.",
    "dynamics": "Overdamped flow from F with seeded noise on a periodic chain of hairs (the "
    "paper's Fig. 5): the final state of every hair and gap, energies, and a figure and film "
    "with --out. Time in units of the relaxation time tau.",
}


def _parser():
    from jaxhair import __version__

    ap = _Parser(prog="jaxhair", description=__doc__.splitlines()[0] + " " + _UNITS)
    ap.add_argument("--version", action="version", version=f"jaxhair {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def add(name, summary):
        return sub.add_parser(name, help=summary, description=_HELP[name] + " " + _UNITS)

    def scene_args(p, need_point=False, states=("P1", "P2")):
        p.add_argument("--state", choices=states, default="P1")
        p.add_argument("--D", type=float, default=2.0, help="hair spacing D/L (default 2)")
        p.add_argument("--omega", type=float, default=0.0, help="root tilt [deg]")
        p.add_argument("--3d", dest="three_d", action="store_true", help="3D array mapping")
        p.add_argument("--a-over-dy", dest="a_over_dy", type=float, default=0.25)
        p.add_argument(
            "--pressure",
            type=float,
            default=0.0,
            help="Laplace pressure P = p L / gamma = L / R, |P| D / 2 < 1 (default 0; P > 0: "
            "liquid pressure above the gas's, interfaces sag into the gaps)",
        )
        if need_point:
            p.add_argument("--theta", type=float, required=True, help="Young angle [deg]")
            p.add_argument("--w", type=float, required=True, help="w = sqrt(gamma/K) L")

    p = add("reproduce", "write the paper's figures and their data")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_reproduce)

    p = add("phase", "metastability map on a (theta, w) grid with boundaries")
    scene_args(p)
    p.add_argument("--grid", default="101x101", help="NTHETAxNW (default 101x101)")
    p.add_argument("--theta-min", dest="theta_min", type=float, default=30.0)
    p.add_argument("--theta-max", dest="theta_max", type=float, default=150.0)
    p.add_argument("--w-max", dest="w_max", type=float, default=3.0)
    p.add_argument("--out", required=True, help="output PNG (data beside it)")
    p.add_argument(
        "--discrete", action="store_true", help="discrete minimiser + Hessian verdict beside"
    )
    p.add_argument("--n", type=int, default=32, help="segments per hair for --discrete")
    p.add_argument("--chunk", type=int, default=16, help="w rows per chunk (default 16)")
    p.add_argument(
        "--chunks",
        default=None,
        help="keep resumable chunk files here (default: a hidden directory beside --out, "
        "removed once the figure is written)",
    )
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_phase)

    p = add("shape", "draw hairs and interface at one point")
    scene_args(p, need_point=True, states=("P1", "P2", "F"))
    p.add_argument("--out", required=True, help="output PNG (data beside it)")
    p.set_defaults(func=cmd_shape)

    p = add("boundaries", "phase boundaries solved from their equations")
    scene_args(p)
    p.add_argument("--w-max", dest="w_max", type=float, default=3.0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_boundaries)

    p = add("point", "equilibria at one parameter point")
    scene_args(p, need_point=True, states=("P1", "P2", "F"))
    p.add_argument("--n", type=int, default=64, help="segments per hair of the discrete check")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_point)

    def drop_args(p):
        p.add_argument("--theta", type=float, required=True, help="Young angle [deg]")
        p.add_argument("--w", type=float, required=True, help="w = sqrt(gamma/K) L")
        p.add_argument("--D", type=float, default=2.0, help="hair spacing D/L (default 2)")
        p.add_argument("--omega", type=float, default=0.0, help="root tilt [deg]")
        p.add_argument(
            "--hairs", dest="row_hairs", type=int, default=24, help="hairs in the row (>= 3)"
        )
        p.add_argument("--span", type=int, default=None, help="gaps under the placed drop")
        p.add_argument(
            "--n", dest="drop_segments", type=int, default=8, help="segments per hair (default 8)"
        )
        p.add_argument("--json", action="store_true")
        p.add_argument("--out", default=None, help="directory for the figure and its data")

    p = add("drop", "one equilibrium drop on a finite row of hairs")
    drop_args(p)
    p.add_argument("--area", type=float, required=True, help="liquid area A [L^2]")
    p.set_defaults(func=cmd_drop)

    p = add("hysteresis", "the hysteresis loop of a drop: advancing, receding, retention")
    drop_args(p)
    p.add_argument("--area-min", dest="area_min", type=float, required=True, help="[L^2]")
    p.add_argument("--area-max", dest="area_max", type=float, required=True, help="[L^2]")
    p.add_argument("--steps", type=int, default=200, help="steps each way (default 200)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_hysteresis)

    p = add("dynamics", "overdamped flow from F on a chain of hairs (Fig. 5)")
    p.add_argument("--theta", type=float, required=True, help="Young angle [deg]")
    p.add_argument("--w", type=float, required=True, help="w = sqrt(gamma/K) L")
    p.add_argument("--D", type=float, default=2.0, help="hair spacing D/L (default 2)")
    p.add_argument("--omega", type=float, default=0.0, help="root tilt [deg]")
    p.add_argument("--hairs", type=int, default=32, help="hairs in the periodic chain")
    p.add_argument("--seeds", type=int, default=16, help="runs (seeds seed .. seed+seeds-1)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--noise", type=float, default=1e-3, help="rms initial tip-angle noise [rad]")
    p.add_argument("--n", type=int, default=12, help="segments per hair (default 12)")
    p.add_argument("--t-max", dest="t_max", type=float, default=2.0e4, help="time limit [tau]")
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", default=None, help="directory for the figure and the film")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_dynamics)
    return ap


def check_args(args):
    """Host-side range checks of parsed arguments (raises the command's input error, whose text
    names the parameter and its allowed range); also used by the docs' snippet test to check a
    documented command line without running it."""
    _check_common(args)
    _check_ranges(args)


def _check_ranges(args):
    """Ranges of the options only some subcommands have (segments, chain, grid, theta range)."""
    if getattr(args, "n", None) is not None:
        _require("--n", args.n, 2, 4096, "[2, 4096] segments", lo_open=False, hi_open=False)
    if getattr(args, "hairs", None) is not None:
        _require("--hairs", args.hairs, 2, 4096, "[2, 4096]", lo_open=False, hi_open=False)
        _require("--seeds", args.seeds, 1, 10**5, "[1, 100000]", lo_open=False, hi_open=False)
        _require("--seed", args.seed, 0, 2**31 - 1, "[0, 2^31 - 1]", lo_open=False)
        _require("--noise", args.noise, 0.0, 0.5, "[0, 0.5] rad", lo_open=False, hi_open=False)
        _require("--t-max", args.t_max, 1.0, 1e8, "[1, 1e8] tau", lo_open=False, hi_open=False)
        if args.n > 256:
            raise _InputError(f"--n = {args.n!r} is outside the allowed range [2, 256]")
    if getattr(args, "row_hairs", None) is not None:
        _check_drop(args)
    if getattr(args, "w_max", None) is not None:
        _require("--w-max", args.w_max, 0.0, math.inf, "(0, inf)")
    if getattr(args, "chunk", None) is not None:
        _require("--chunk", args.chunk, 1, 10**6, "[1, 1000000] rows", lo_open=False)
    if getattr(args, "grid", None) is not None:
        args.grid_shape = _parse_grid(args.grid)
    if getattr(args, "theta_min", None) is not None:
        _require("--theta-min", args.theta_min, 0.0, 180.0, "(0, 180) deg")
        _require("--theta-max", args.theta_max, args.theta_min, 180.0, "(theta-min, 180) deg")


def _check_drop(args):
    """The drop commands' ranges (jaxhair.drop.check_drop_args), as the command's one line."""
    from jaxhair.drop.protocol import check_drop_args

    _require("--n", args.drop_segments, 2, 64, "[2, 64] segments", lo_open=False, hi_open=False)
    area = getattr(args, "area", None)
    area_min = getattr(args, "area_min", None)
    try:
        check_drop_args(
            args.row_hairs,
            area if area is not None else area_min,
            args.D,
            steps=getattr(args, "steps", None),
            area_max=getattr(args, "area_max", None),
            span=args.span,
        )
    except ValueError as err:
        text = str(err)
        for name, flag in (
            ("hairs", "--hairs"),
            ("area_max", "--area-max"),
            ("steps", "--steps"),
            ("span", "--span"),
        ):
            if text.startswith(name + " "):
                text = flag + text[len(name) :]
                break
        else:
            text = ("--area" if area is not None else "--area-min") + text[len("area") :]
        raise _InputError(text.replace("area_min", "--area-min")) from None


def _drop_block(drop, D):
    """The JSON block of one drop (jaxhair.drop.Drop)."""
    import numpy as np

    from jaxhair.drop import states
    from jaxhair.results import message

    r, m = drop.result, drop.result.margins
    il, ir = drop.i_left, drop.i_right
    hairs, gaps = states(il, ir, drop.gap_codes)
    deg = lambda v: _num(float(v) / DEG)  # noqa: E731
    return {
        "theta_app_left_deg": deg(m.theta_left),
        "theta_app_right_deg": deg(m.theta_right),
        "pressure": _num(m.pressure),
        "i_left": il,
        "i_right": ir,
        "x_left": _num(r.tip_x[il]),
        "x_right": _num(r.tip_x[ir]),
        "span_gaps": ir - il,
        "hair_states": hairs,
        "gap_states": gaps,
        "energy": _num(r.energy),
        "area": _num(r.area),
        "metastable": bool(r.metastable) and not drop.stopped,
        "reason": message(int(r.reason)),
        "stopped": drop.stopped,
        "converged": bool(r.converged),
        "iterations": int(r.iterations),
        "grad_norm": _num(r.grad_norm),
        "min_eigenvalue": _num(r.min_eigenvalue),
        "margins_deg": {
            "advance_left": deg(m.advance_left),
            "advance_right": deg(m.advance_right),
            "recede_left": deg(m.recede_left),
            "recede_right": deg(m.recede_right),
        },
        "tip_psi_deg": [deg(v) for v in np.asarray(r.tip_psi)],
        "contacts": np.asarray(r.contacts).tolist(),
        "jumps": drop.jumps,
    }


def cmd_drop(args):
    """`jaxhair drop`: one equilibrium drop on a row (jaxhair.drop.equilibrium)."""
    from jaxhair import drop as dr

    t0 = time.perf_counter()
    d = dr.equilibrium(*_drop_inputs(args), area=args.area, **_drop_options(args))
    out = _drop_block(d, args.D)
    out["parameters"] = _drop_parameters(args, t0, area=args.area)
    if args.out:
        from jaxhair import drop_plot, figures

        fig = drop_plot.plot_drop(d, args.D, args.omega * DEG, title=_drop_title(args))
        figures.write_figure(fig, args.out, "drop", {"q": d.result.q}, out)
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"theta_app {out['theta_app_left_deg']:.2f} / {out['theta_app_right_deg']:.2f} deg, "
            f"P = {out['pressure']:.5f}, span {out['span_gaps']} gaps, E = {out['energy']:.6f}, "
            f"metastable {out['metastable']} ({out['reason']})"
        )
    return 0


def _drop_inputs(args):
    """(theta [rad], w, D, omega [rad]) of the drop commands."""
    return args.theta * DEG, args.w, args.D, args.omega * DEG


def _drop_options(args):
    """The row's options shared by the drop commands."""
    return {"n_hairs": args.row_hairs, "span": args.span, "n_segments": args.drop_segments}


def _drop_parameters(args, t0, **extra):
    """The parameters block of the drop commands' JSON (and of their figures' .json)."""
    return {
        "theta_deg": args.theta,
        "w": args.w,
        "D": args.D,
        "omega_deg": args.omega,
        "hairs": args.row_hairs,
        **extra,
        "segments": args.drop_segments,
        "wall_s": time.perf_counter() - t0,
    }


def _drop_title(args):
    return (
        f"theta = {args.theta} deg, w = {args.w}, D = {args.D}, Omega = {args.omega} deg, "
        f"{args.row_hairs} hairs"
    )


def cmd_hysteresis(args):
    """`jaxhair hysteresis`: the quasi-static loop of a drop (jaxhair.drop.hysteresis)."""
    from jaxhair import drop as dr

    t0 = time.perf_counter()
    loop = dr.hysteresis(
        *_drop_inputs(args),
        area_min=args.area_min,
        area_max=args.area_max,
        steps=args.steps,
        progress=not args.quiet,
        **_drop_options(args),
    )
    out = dr.loop_summary(loop)
    out["jumps"] = loop.jumps
    out["area_error_max"] = _num(loop.area_error.max()) if loop.area.size else None
    out["loop"] = {
        "area": loop.area.tolist(),
        "branch": loop.branch.tolist(),
        "theta_left_deg": (loop.theta_left / DEG).tolist(),
        "theta_right_deg": (loop.theta_right / DEG).tolist(),
        "i_left": loop.i_left.tolist(),
        "i_right": loop.i_right.tolist(),
        "pressure": loop.pressure.tolist(),
        "gap_states": [
            dr.states(il, ir, codes)[1]
            for il, ir, codes in zip(loop.i_left, loop.i_right, loop.gap_codes, strict=True)
        ],
    }
    out["parameters"] = _drop_parameters(
        args, t0, area_min=args.area_min, area_max=args.area_max, steps=args.steps
    )
    if args.out:
        from jaxhair import drop_plot, figures

        fig = drop_plot.plot_loop(loop, D=args.D, omega=args.omega * DEG, title=_drop_title(args))
        data = {"area": loop.area, "theta_left": loop.theta_left, "theta_right": loop.theta_right}
        figures.write_figure(fig, args.out, "hysteresis", data, out["parameters"])
    if args.json:
        print(json.dumps(out))
    else:
        print(
            json.dumps(
                {
                    k: out[k]
                    for k in (
                        "advancing_deg",
                        "receding_deg",
                        "hysteresis_deg",
                        "retention_force",
                        "stopped",
                    )
                }
            )
        )
    return 0


def main(argv=None):
    """The `jaxhair` command (``argv`` defaults to sys.argv): the exit status, 2 with one line
    on stderr for bad input."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a one-line usage error (2)
        return exc.code
    try:
        check_args(args)
    except _InputError as err:
        print(f"jaxhair: error: {err}", file=sys.stderr)
        return 2
    _setup_jax()
    return args.func(args) or 0


if __name__ == "__main__":
    sys.exit(main())
