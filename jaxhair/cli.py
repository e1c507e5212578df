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


def _setup_jax():
    import jax

    from jaxhair import runtime

    jax.config.update("jax_enable_x64", True)
    runtime.configure()  # persistent compile cache, synchronous CPU dispatch


def cmd_boundaries(args):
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
    print(json.dumps(out) if args.json else _pretty(out))


def _pretty(out):
    lines = []
    for key in ("critical_point", "cusp"):
        if key in out:
            lines.append(f"{key}: {out[key]}")
    for name, pts in out["curves"].items():
        lines.append(f"{name}: {len(pts)} points")
    return "\n".join(lines)


def _num(x):
    """A float for JSON, or None where it is not finite (JSON has no NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _discrete_point(scene, p, eq, n_segments):
    """Minimise the discrete energy at one point, warm-started from the analytic solution, and
    classify the result (jaxhair.stability: Hessian on the free variables, KKT test at a bound,
    Gibbs pinning).

    Start: the exact shape of the lowest-energy stable analytic equilibrium (pinned ones first),
    so that the minimiser lands on the discrete counterpart of that state; without one, the
    straight hair at s0 = 0.5 (it slides to F or C). ``min_eigenvalue`` is the smallest
    eigenvalue of the Hessian on the free variables (s0, q) [gamma L] (jaxhair.stability).
    """
    import dataclasses

    import numpy as np

    from jaxhair import discrete, minimise, stability

    mesh = discrete.mesh(n_segments)
    stable = np.asarray(eq.valid & eq.stable)
    s0_start = 0.5
    if stable.any():
        energy = np.where(stable, np.asarray(eq.energy), np.inf)
        energy = np.where(np.asarray(eq.pinned), energy, energy + 1e6)  # pinned ones first
        s0_start = float(np.asarray(eq.s0)[int(np.argmin(energy))])
        y0 = stability.exact_start(scene, p, mesh, s0_start)
    else:
        y0 = discrete.initial_guess(scene, p, mesh, s0_start)
    options = dataclasses.replace(minimise.default_options(), hessian_check="none")
    res = minimise.minimise(scene, p, mesh, y0, options=options)
    cl = stability.classify(scene, p, res, mesh)
    return {
        "state": stability.state_name(cl.state),
        "s0": _num(cl.s0),
        "energy": _num(cl.energy),
        "min_eigenvalue": _num(cl.min_eigenvalue),
        "converged": bool(cl.converged),
        "iterations": int(cl.iterations),
        "metastable": bool(cl.metastable),
        "pinned": bool(cl.pinned),
        "reason": stability.reason_text(cl.reason, cl.failure),
        "n_segments": n_segments,
    }


def cmd_point(args):
    import jax.numpy as jnp
    import numpy as np

    from jaxhair import analytic
    from jaxhair.params import HairParams, Scene

    scene = Scene(args.state, tilted=args.omega != 0.0, three_d=args.three_d)
    p = HairParams(
        theta=jnp.asarray(args.theta * DEG),
        w=jnp.asarray(args.w),
        D=jnp.asarray(args.D),
        omega=jnp.asarray(args.omega * DEG),
        a_over_dy=jnp.asarray(args.a_over_dy if args.three_d else 0.0),
    )
    eq = analytic.equilibria(scene, p)
    rows = []
    for i in np.flatnonzero(np.asarray(eq.valid)):
        rows.append(
            {
                "s0": float(eq.s0[i]),
                "alpha_deg": float(eq.alpha[i]) / DEG,
                "psi_tip_deg": float(eq.psi_tip[i]) / DEG,
                "energy": float(eq.energy[i]),
                "stable": bool(eq.stable[i]),
                "pinned": bool(eq.pinned[i]),
            }
        )
    out = {
        "analytic": rows,
        # false (with the reason) where an equilibrium could not be computed: never a silently
        # shorter list
        "analytic_complete": bool(eq.complete),
        "analytic_reason": analytic.equilibria_failure_reason(eq.reason),
        "suspended_metastable": bool(eq.suspended_metastable),
        "discrete": _discrete_point(scene, p, eq, args.n),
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
    import shutil

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from jaxhair import minimise, stability, sweep
    from jaxhair.figures import phase_boundaries, plot_phase_boundaries, write_figure
    from jaxhair.params import Scene

    n_theta, n_w = args.grid_shape
    scene = Scene(args.state, tilted=args.omega != 0.0, three_d=args.three_d)
    theta_deg = np.linspace(args.theta_min, args.theta_max, n_theta)
    w = np.linspace(args.w_max / n_w, args.w_max, n_w)
    a = args.a_over_dy if args.three_d else 0.0
    stem = Path(str(Path(args.out).with_suffix("")))
    chunks = Path(args.chunks) if args.chunks else stem.parent / f".{stem.name}.chunks"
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
            out_dir=chunks,
            chunk=args.chunk,
            progress=not args.quiet,
        )
    except ValueError as err:  # a --chunks directory of another sweep
        print(f"jaxhair: error: --chunks: {err}", file=sys.stderr)
        return 2
    curves = phase_boundaries(
        args.state, args.D, args.omega, a if args.three_d else None, args.w_max
    )
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    code = verdict["partial_metastable"] * 1 + verdict["suspended_metastable"] * 2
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
    data = {"theta_deg": theta_deg, "w": w, **verdict, "curves": curves["curves"]}
    params = {k: getattr(args, k) for k in ("state", "D", "omega", "three_d", "a_over_dy")}
    params.update(grid=[n_theta, n_w], theta_min=args.theta_min, theta_max=args.theta_max)
    params.update(w_max=args.w_max, source="analytic verdict grid + analytic boundaries")
    if args.discrete:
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxhair.figures import draw_profile_inset, hair_profile_points, write_figure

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
    write_figure(
        fig, stem.parent, stem.name, data, {"theta_deg": args.theta, "w": args.w, "D": args.D}
    )
    return 0


def cmd_reproduce(args):
    from jaxhair.reproduce import reproduce

    t0 = time.perf_counter()
    written = reproduce(args.out, progress=not args.quiet)
    if not args.quiet:
        print(f"wrote {len(written)} files to {args.out} in {time.perf_counter() - t0:.0f} s")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (status 2), as the command's contract promises."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser():
    ap = _Parser(prog="jaxhair", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def scene_args(p, need_point=False):
        p.add_argument("--state", choices=("P1", "P2"), default="P1")
        p.add_argument("--D", type=float, default=2.0, help="hair spacing D/L (default 2)")
        p.add_argument("--omega", type=float, default=0.0, help="root tilt [deg]")
        p.add_argument("--3d", dest="three_d", action="store_true", help="3D array mapping")
        p.add_argument("--a-over-dy", dest="a_over_dy", type=float, default=0.25)
        if need_point:
            p.add_argument("--theta", type=float, required=True, help="Young angle [deg]")
            p.add_argument("--w", type=float, required=True, help="w = sqrt(gamma/K) L")

    p = sub.add_parser("reproduce", help="write the paper's figures and their data")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("phase", help="metastability map on a (theta, w) grid with boundaries")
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

    p = sub.add_parser("shape", help="draw hairs and interface at one point")
    scene_args(p, need_point=True)
    p.add_argument("--out", required=True, help="output PNG (data beside it)")
    p.set_defaults(func=cmd_shape)

    p = sub.add_parser("boundaries", help="phase boundaries solved from their equations")
    scene_args(p)
    p.add_argument("--w-max", dest="w_max", type=float, default=3.0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_boundaries)

    p = sub.add_parser("point", help="equilibria at one parameter point")
    scene_args(p, need_point=True)
    p.add_argument("--n", type=int, default=64, help="segments per hair of the discrete check")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_point)
    return ap


def main(argv=None):
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a one-line usage error (2)
        return exc.code
    try:
        _check_common(args)
        if getattr(args, "n", None) is not None:
            _require("--n", args.n, 2, 4096, "[2, 4096] segments", lo_open=False, hi_open=False)
        if getattr(args, "w_max", None) is not None:
            _require("--w-max", args.w_max, 0.0, math.inf, "(0, inf)")
        if getattr(args, "chunk", None) is not None:
            _require("--chunk", args.chunk, 1, 10**6, "[1, 1000000] rows", lo_open=False)
        if getattr(args, "grid", None) is not None:
            args.grid_shape = _parse_grid(args.grid)
        if getattr(args, "theta_min", None) is not None:
            _require("--theta-min", args.theta_min, 0.0, 180.0, "(0, 180) deg")
            _require("--theta-max", args.theta_max, args.theta_min, 180.0, "(theta-min, 180) deg")
    except _InputError as err:
        print(f"jaxhair: error: {err}", file=sys.stderr)
        return 2
    _setup_jax()
    return args.func(args) or 0


if __name__ == "__main__":
    sys.exit(main())
