"""Discrete (Hessian) verdicts against the analytic core on full (theta, w) grids, and the
convergence of discrete phase boundaries in N. Writes benchmarks/VERDICTS.md.

    python benchmarks/bench_verdicts.py            # full grids (theta step 1 deg, w step 0.05)
    python benchmarks/bench_verdicts.py --quick    # coarse grids, fewer N (a smoke run)

Part 1. For D/L = 2, P1 with Omega = 0, +5 and -5 deg and P2, in 2D and in 3D (a/Dy = 0.25),
``stability.discrete_verdict_grid`` (N = 32) is compared with ``sweep.analytic_verdict_grid``
at every grid point "away from a boundary": the analytic verdict (partial and suspended) is the
same at all 5 x 5 points of the box theta +- 0.5 deg, w +- 0.02 around it
(``stability.away_from_boundaries``). Mismatches elsewhere are counted separately.

Part 2. Discrete boundaries located by multisection on the discrete verdict at fixed w: the
P1 -> F fold at w = 1.5 (``boundaries.fold_curve``) and the depinning boundary at the w where
``boundaries.depinning_curve`` passes s0 = 0.5, for N = 8 .. 128; the error against the
analytic value and the observed order.
"""

from __future__ import annotations

import argparse
import math
import platform
import subprocess
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402

from jaxhair import boundaries, sweep  # noqa: E402
from jaxhair import stability as stb  # noqa: E402
from jaxhair.params import HairParams, Scene  # noqa: E402

DEG = math.pi / 180.0
D = 2.0
A_DY = 0.25
HERE = Path(__file__).resolve().parent


def _scenes():
    out = []
    for three_d in (False, True):
        tag = "3D" if three_d else "2D"
        out.append((f"P1 vertical {tag}", Scene("P1", three_d=three_d), 0.0))
        out.append((f"P1+ (Omega = +5 deg) {tag}", Scene("P1", True, three_d), 5 * DEG))
        out.append((f"P1- (Omega = -5 deg) {tag}", Scene("P1", True, three_d), -5 * DEG))
        out.append((f"P2 vertical {tag}", Scene("P2", three_d=three_d), 0.0))
    return out


def grid_run(name, scene, omega, theta, w, chunk, n_segments):
    """Discrete verdicts in chunks of ``chunk`` w rows (the last chunk padded), analytic
    verdicts and the away-from-boundary mask; returns a dict of counts."""
    t0 = time.perf_counter()
    parts = []
    for c in range(math.ceil(len(w) / chunk)):
        rows = w[c * chunk : (c + 1) * chunk]
        wr = np.pad(rows, (0, chunk - len(rows)), mode="edge")
        p = HairParams(jnp.asarray(theta), jnp.asarray(wr), D, omega, A_DY)
        v = stb.discrete_verdict_grid(scene, p, n_segments=n_segments)
        parts.append({k: np.asarray(a)[: len(rows)] for k, a in v._asdict().items()})
    v = {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}
    t_disc = time.perf_counter() - t0
    p = HairParams(jnp.asarray(theta), jnp.asarray(w), D, omega, A_DY)
    a = sweep.analytic_verdict_grid(scene, p)
    away = stb.away_from_boundaries(scene, p, n_sub=5)
    pm_a, sm_a = np.asarray(a.partial_metastable), np.asarray(a.suspended_metastable)
    mis_p = pm_a != v["partial_metastable"]
    mis_s = sm_a != v["suspended_metastable"]
    both = pm_a & v["partial_metastable"]
    ds0 = np.abs(np.asarray(a.s0) - v["s0"])[both]
    de = np.abs(np.asarray(a.energy) - v["energy"])[both]
    reasons = {stb.REASONS[k].split(":")[0]: int(np.sum(v["reason"] == k)) for k in stb.REASONS}
    out = dict(
        name=name,
        points=pm_a.size,
        away=int(away.sum()),
        partial_an=int((pm_a & away).sum()),
        bad_p=int((mis_p & away).sum()),
        bad_s=int((mis_s & away).sum()),
        near_p=int((mis_p & ~away).sum()),
        near_s=int((mis_s & ~away).sum()),
        ds0=float(ds0.max(initial=0.0)),
        de=float(de.max(initial=0.0)),
        t_disc=t_disc,
        t_total=time.perf_counter() - t0,
        reasons={k: n for k, n in reasons.items() if n},
    )
    if out["bad_p"] or out["bad_s"]:
        for i, j in list(zip(*np.nonzero((mis_p | mis_s) & away), strict=True))[:10]:
            print(
                f"  MISMATCH {name}: w={w[i]:.3f} theta={theta[j] / DEG:.2f} deg, analytic "
                f"{pm_a[i, j]}/{sm_a[i, j]}, discrete {v['partial_metastable'][i, j]}/"
                f"{v['suspended_metastable'][i, j]}: {stb.reason_text(v['reason'][i, j])}",
                flush=True,
            )
    return out


def multisect(scene, w, lo, hi, n_segments, rounds, k=15):
    """theta where the discrete ``partial_metastable`` flips between ``lo`` (True) and ``hi``
    (False) at this w: ``rounds`` rounds of ``k`` interior points (one batch each)."""
    for _ in range(rounds):
        th = np.linspace(lo, hi, k + 2)
        p = HairParams(jnp.asarray(th), jnp.asarray([w]), D)
        pm = np.asarray(
            stb.discrete_verdict_grid(scene, p, n_segments=n_segments).partial_metastable
        )[0]
        if not (pm[0] and not pm[-1]):
            return math.nan
        i = int(np.argmin(pm))  # first False
        lo, hi = th[i - 1], th[i]
    return 0.5 * (lo + hi)


def boundary_convergence(ns, rounds):
    sc = Scene("P1")
    out = []
    w_f = 1.5
    th_f = float(boundaries.fold_curve(sc, jnp.asarray([w_f]), D).theta[0])
    dep = boundaries.depinning_curve(sc, jnp.asarray([0.5]), D)
    th_d, w_d = float(dep.theta[0]), float(dep.w[0])
    # fold: metastable below (lo), not above; depinning: depinned below, metastable above ->
    # flip the bracket by searching on the reversed order
    for label, w, th_an, sign in (
        ("P1 -> F fold, w = 1.5", w_f, th_f, +1),
        (f"depinning (P1 -> C), w = {w_d:.6f}", w_d, th_d, -1),
    ):
        rows = []
        for n in ns:
            t0 = time.perf_counter()
            lo, hi = th_an - sign * 0.5 * DEG, th_an + sign * 0.5 * DEG
            th = multisect(sc, w, lo, hi, n, rounds)
            rows.append((n, th, th - th_an, time.perf_counter() - t0))
            print(
                f"  {label}: N = {n}: {th / DEG:.7f} deg (err {(th - th_an) / DEG:+.2e})",
                flush=True,
            )
        out.append((label, th_an, rows))
    return out


def _order(errs, ns):
    e = np.abs(np.asarray(errs, float))
    return [math.log(e[i] / e[i + 1]) / math.log(ns[i + 1] / ns[i]) for i in range(len(e) - 1)]


def machine():
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = Path("/proc/loadavg").read_text().split()[:3]
    except OSError:
        load = ["?"]
    nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    return (
        f'`nproc` = {nproc}, CPU "{model}" (/proc/cpuinfo), load average {" ".join(load)} at '
        f"the end of the run (shared machine); Python {platform.python_version()}, jax "
        f"{jax.__version__} ({jax.default_backend()}, float64), numpy {np.__version__}, scipy "
        f"{scipy.__version__}"
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(HERE / "VERDICTS.md"))
    args = ap.parse_args()
    t_start = time.perf_counter()
    if args.quick:
        theta = np.radians(np.arange(40.0, 140.01, 5.0))
        w = np.round(np.arange(0.1, 3.0001, 0.2), 10)
        ns, rounds, chunk = (8, 16, 32), 4, 8
    else:
        theta = np.radians(np.arange(40.0, 140.01, 1.0))
        w = np.round(np.arange(0.1, 3.0001, 0.05), 10)
        ns, rounds, chunk = (8, 16, 32, 64, 128), 6, 8
    n_seg = 32
    results = []
    for name, scene, omega in _scenes():
        r = grid_run(name, scene, omega, theta, w, chunk, n_seg)
        print(
            f"{name}: {r['away']}/{r['points']} away, mismatches away {r['bad_p']} partial "
            f"{r['bad_s']} suspended; near {r['near_p']}/{r['near_s']}; {r['t_total']:.0f} s",
            flush=True,
        )
        results.append(r)
    conv = boundary_convergence(ns, rounds)
    total = time.perf_counter() - t_start
    cmd = "python benchmarks/bench_verdicts.py" + (" --quick" if args.quick else "")
    md = [
        "# Discrete (Hessian) verdicts vs the analytic core (`jaxhair.stability`), D/L = 2",
        "",
        f"Command (wall {total / 60:.1f} min on the machine below):",
        "",
        "```bash",
        f"cd /work/main && .venv/bin/python {cmd.split(' ', 1)[1]}",
        "```",
        "",
        f"Machine: {machine()}.",
        "",
        "## Verdict maps",
        "",
        f"Grid: theta = {theta[0] / DEG:.0f} .. {theta[-1] / DEG:.0f} deg ({len(theta)} points), "
        f"w = {w[0]:.2f} .. {w[-1]:.2f} ({len(w)} points); 3D uses a/Dy = {A_DY}. Discrete: "
        f"`stability.discrete_verdict_grid`, N = {n_seg} segments (1 below s0), starts "
        f"{stb.DEFAULT_STARTS} + the F configuration, chunks of {chunk} w rows. Analytic: "
        "`sweep.analytic_verdict_grid` (257-point s0 grid). A point is *away from a boundary* "
        "when the analytic verdict (partial and suspended) is the same at all 5 x 5 points of "
        "the box theta +- 0.5 deg, w +- 0.02 (`stability.away_from_boundaries`).",
        "",
        "| scene | points | away | analytic partial (away) | mismatches away: partial / "
        "suspended | mismatches near a boundary | max dS0 | max dE [gamma L] | time [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        md.append(
            f"| {r['name']} | {r['points']} | {r['away']} | {r['partial_an']} | "
            f"**{r['bad_p']} / {r['bad_s']}** | {r['near_p']} / {r['near_s']} | {r['ds0']:.1e} | "
            f"{r['de']:.1e} | {r['t_total']:.0f} |"
        )
    md += [
        "",
        "max dS0, max dE: largest differences of the chosen minimum's s0 and energy where both "
        "verdicts have a partial state (discrete O(h^2) error plus the analytic s0-grid "
        "interpolation). Time: discrete + analytic + mask, compilation included.",
        "",
        "Reasons of the reported point (discrete), per scene:",
        "",
    ]
    for r in results:
        md.append(f"- {r['name']}: " + ", ".join(f"{k}: {n}" for k, n in r["reasons"].items()))
    md += [
        "",
        "## Discrete boundaries converge to the analytic ones",
        "",
        f"Multisection on the discrete `partial_metastable` at fixed w ({rounds} rounds of 15 "
        "points from a +-0.5 deg bracket, resolution below 1e-6 deg in the full run), P1 "
        "vertical 2D; analytic references from `boundaries.fold_curve` and "
        "`boundaries.depinning_curve` (its s0 = 0.5 point).",
        "",
    ]
    for label, th_an, rows in conv:
        errs = [r[2] for r in rows]
        nn = [r[0] for r in rows]
        orders = _order(errs, nn)
        md += [
            f"**{label}**: analytic theta = {th_an / DEG:.7f} deg.",
            "",
            "| N | discrete theta [deg] | error [deg] | observed order | time [s] |",
            "|---|---|---|---|---|",
        ]
        for i, (n, th, err, t) in enumerate(rows):
            o = f"{orders[i - 1]:.2f}" if i > 0 else ""
            md.append(f"| {n} | {th / DEG:.7f} | {err / DEG:+.3e} | {o} | {t:.0f} |")
        fit = -np.polyfit(np.log(nn), np.log(np.abs(errs)), 1)[0]
        md += ["", f"Least-squares order over all N: {fit:.2f}.", ""]
    text = "\n".join(md) + "\n"
    Path(args.out).write_text(text)
    print(text)
    bad = sum(r["bad_p"] + r["bad_s"] for r in results)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
