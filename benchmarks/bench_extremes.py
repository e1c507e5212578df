"""Robustness sweep over stiff and extreme inputs (issue 7), and float32 accuracy.

Sections (each prints a markdown table; everything is also written to ``extremes.json``):

1. analytic: the analytic core (``shape_fixed_s0``, ``theta_eq``, ``free_energy`` and their
   gradients in s0, w, D, omega, theta; ``equilibria``) on a grid over w in [1e-3, 50], theta in
   [1, 179] deg, D/L in [0.05, 100], tilt in [-30, 30] deg, s0 including 1e-9 and 1 - 1e-9, the
   elliptic parameter m within 1e-12 of 1, and the critical point itself. A point *fails
   unflagged* if a value or gradient is NaN/Inf without ``ok = False`` and a reason code (or an
   ok value has a non-finite gradient); it is *flagged* if ``ok = False`` with a reason.
2. minimiser: ``jaxhair.minimise.minimise`` on the same kind of grid for N = 8 .. 1024, P1
   (tilted) and P2. Unflagged failure: a converged point with a non-finite field or gradient
   (jax.grad of ``discrete.energy``), with |grad| > gtol, or whose verdict the analytic core
   contradicts where it can decide (see :func:`verdicts`); flagged: ``converged = False`` with a
   failure code. Rates are per region; "interior" is w in [0.05, 10], D in [0.2, 20], theta in
   [5, 175] deg and, for the analytic core, s0 in [0.01, 0.99].
3. float32 (``--float32``): the core comparisons in a child process with ``JAX_ENABLE_X64=0``
   against float64 here, and where the Hessian verdict becomes unreliable.

Usage:  python benchmarks/bench_extremes.py [--quick] [--float32] [--out DIR]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = "--float32-child" in sys.argv
if not CHILD:
    import jax

    jax.config.update("jax_enable_x64", True)
else:  # the float32 child: the flag must be off before JAX starts
    os.environ["JAX_ENABLE_X64"] = "0"
    import jax

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxhair import analytic as an  # noqa: E402
from jaxhair import discrete as dd  # noqa: E402
from jaxhair import minimise as mm  # noqa: E402
from jaxhair import runtime  # noqa: E402
from jaxhair.closed_forms import critical_w  # noqa: E402
from jaxhair.params import HairParams, Scene  # noqa: E402

DEG = math.pi / 180.0


def log(*a):
    print(*a, flush=True)


# ---------------------------------------------------------------- grids and regions


def region_of(theta_deg, w, D, s0=None):
    """Region label per point: "interior" or the first boundary it touches."""
    theta_deg, w, D = (np.asarray(x, float) for x in (theta_deg, w, D))
    lab = np.full(np.broadcast(theta_deg, w, D).shape, "interior", dtype=object)
    rules = [
        (w < 0.05, "w < 0.05 (stiff)"),
        (w > 10.0, "w > 10 (floppy)"),
        (D < 0.2, "D < 0.2"),
        (D > 20.0, "D > 20"),
        ((theta_deg < 5) | (theta_deg > 175), "theta within 5 deg of 0/180"),
    ]
    if s0 is not None:
        s0 = np.asarray(s0, float)
        rules.append(((s0 < 0.01) | (s0 > 0.99), "s0 within 0.01 of 0/1"))
    for mask, name in reversed(rules):  # earlier rules win
        lab = np.where(mask, name, lab)
    return lab


def rate_table(labels, flagged, unflagged):
    """{region: (n, flagged, unflagged)} over the label set, plus "all"."""
    out = {}
    for lab in sorted(set(labels.tolist())) + ["all"]:
        sel = np.ones_like(flagged, bool) if lab == "all" else labels == lab
        out[lab] = (int(sel.sum()), int(flagged[sel].sum()), int(unflagged[sel].sum()))
    return out


def print_table(title, table):
    log(f"\n### {title}\n")
    log("| region | points | flagged | flagged % | unflagged |")
    log("| --- | --- | --- | --- | --- |")
    for lab, (n, f, u) in table.items():
        log(f"| {lab} | {n} | {f} | {100.0 * f / max(n, 1):.2f} | {u} |")


def m_near_one_s0(w, gap=1e-12):
    """s0 at which the shape's elliptic parameter has 1 - m ~ ``gap``: u = w (1 - s0) close to
    K(1 - gap) ~ ln(4/sqrt(gap)) (the physical root has u just below K(m))."""
    u = math.log(4.0 / math.sqrt(gap))
    return 1.0 - u / w


# ---------------------------------------------------------------- section 1: analytic core


def analytic_points(quick):
    ws = (1e-3, 1e-2, 0.05, 0.3, 1.0, 3.0, 10.0, 18.0, 50.0)
    ths = (
        (1.0, 45.0, 89.9, 90.0, 120.0, 179.0)
        if quick
        else (1.0, 30.0, 60.0, 89.9, 90.0, 90.1, 120.0, 150.0, 179.0)
    )
    Ds = (0.05, 0.5, 2.0, 100.0) if quick else (0.05, 0.2, 0.5, 2.0, 10.0, 100.0)
    oms = (-30.0, 0.0, 30.0) if quick else (-30.0, -5.0, 0.0, 5.0, 30.0)
    s0s = (0.0, 1e-9, 0.01, 0.3, 0.7, 0.99, 1 - 1e-9, 1.0)
    pts = list(itertools.product(ths, ws, Ds, oms, s0s))
    # m within 1e-12 of 1: for each w > u_max pick the s0 with 1 - m ~ 1e-12 (and 1e-10, 1e-14)
    for w, D, om, gap in itertools.product((16.0, 20.0, 50.0), Ds, oms, (1e-10, 1e-12, 1e-14)):
        pts.append((100.0, w, D, om, m_near_one_s0(w, gap)))
    # the critical point itself and its neighbourhood, for each D
    for D in Ds:
        w0 = float(critical_w(D))
        for th, dw, s0 in itertools.product(
            (89.999, 90.0, 90.001), (-1e-9, 0.0, 1e-9), (0.5, 0.999999, 1.0)
        ):
            pts.append((th, w0 * (1 + dw), D, 0.0, s0))
    return np.array(pts, float)


def analytic_check(state, pts):
    """Per point: (ok, flagged, unflagged, reason) for the fixed-s0 functions and gradients."""
    tilted = state == "P1"
    scene = Scene(state, tilted=tilted)
    th, w, D, om, s0 = (jnp.asarray(pts[:, i]) for i in range(5))
    th = th * DEG
    om = om * DEG if tilted else jnp.zeros_like(om)

    def fe(s0_, w_, D_, om_, th_):
        return an.free_energy(scene, HairParams(th_, w_, D_, om_), s0_)

    def te(s0_, w_, D_, om_, th_):
        return an.theta_eq(scene, HairParams(th_, w_, D_, om_), s0_)

    p = HairParams(th, w, D, om)
    sh = an.shape_fixed_s0(scene, p, s0)
    F = np.asarray(fe(s0, w, D, om, th))
    T = np.asarray(te(s0, w, D, om, th))
    gF = jax.vmap(jax.grad(fe, argnums=(0, 1, 2, 3, 4)))(s0, w, D, om, th)
    gT = jax.vmap(jax.grad(te, argnums=(0, 1, 2, 3)))(s0, w, D, om, th)
    grads = np.column_stack([np.asarray(g) for g in (*gF, *gT)])
    ok = np.asarray(sh.ok)
    reason = np.asarray(sh.reason)
    finite_vals = np.isfinite(F) & np.isfinite(T)
    finite_grads = np.all(np.isfinite(grads), axis=1)
    has_reason = (reason & ~an.SHAPE_IMPRECISE) > 0  # any failure bit (IMPRECISE is not one)
    unflagged = (ok & ~(finite_vals & finite_grads)) | (~ok & ~has_reason)
    unflagged |= ~ok & (np.isfinite(F) | np.isfinite(T))  # a failed solve must not return numbers
    flagged = ~ok & has_reason
    return ok, flagged, unflagged, reason


def numerical_flag(reason):
    """Flags that mark a numerical limit (saturation, non-finite), as opposed to the absence of
    the configuration (no root: the hairs would overlap or the tip pass the next hair)."""
    return (reason & (an.SHAPE_SATURATED | an.SHAPE_NOT_FINITE)) > 0


def equilibria_check(state, pts):
    """equilibria at the (theta, w, D, omega) points: every valid slot finite, with finite
    energy, slope and angles; returns unflagged per point."""
    tilted = state == "P1"
    scene = Scene(state, tilted=tilted)
    th, w, D, om = (jnp.asarray(pts[:, i]) for i in range(4))
    om = om * DEG if tilted else jnp.zeros_like(om)
    eq = an.equilibria(scene, HairParams(th * DEG, w, D, om))
    valid = np.asarray(eq.valid)
    fields = [
        np.asarray(getattr(eq, f))
        for f in ("s0", "energy", "alpha", "psi0", "psi_tip", "dtheta_ds0")
    ]
    bad = np.zeros(valid.shape, bool)
    for f in fields:
        bad |= valid & ~np.isfinite(f)
        bad |= ~valid & np.isfinite(f)  # an invalid slot must be NaN, not a stale number
    return np.any(bad, axis=1), eq


def section_analytic(quick):
    pts = analytic_points(quick)
    out = {}
    for state in ("P1", "P2"):
        t0 = time.perf_counter()
        q = pts.copy()
        if state == "P2":
            q[:, 3] = 0.0
            q = np.unique(q, axis=0)
        ok, flagged, unflagged, reason = analytic_check(state, q)
        labels = region_of(q[:, 0], q[:, 1], q[:, 2], q[:, 4])
        table = rate_table(labels, flagged, unflagged)
        num = rate_table(labels, flagged & numerical_flag(reason), unflagged)
        qe = np.unique(q[:, :4], axis=0)
        bad_eq, _ = equilibria_check(state, qe)
        dt = time.perf_counter() - t0
        print_table(f"analytic core, {state}: fixed-s0 values and gradients ({dt:.0f} s)", table)
        print_table(f"analytic core, {state}: numerical flags only (saturation, non-finite)", num)
        log(
            f"equilibria at {len(qe)} (theta, w, D, omega) points: {int(bad_eq.sum())} with a "
            "non-finite valid slot or a stale invalid one"
        )
        codes = {an.shape_failure_reason(c): int(np.sum(reason == c)) for c in np.unique(reason)}
        log(f"reason codes: {codes}")
        if unflagged.any():
            log("UNFLAGGED examples (theta deg, w, D, omega deg, s0):", q[unflagged][:5].tolist())
        out[state] = {
            "table": table,
            "equilibria_points": len(qe),
            "equilibria_bad": int(bad_eq.sum()),
            "reasons": codes,
        }
    return out


# ---------------------------------------------------------------- section 2: minimiser


def verdicts(scene, params, res, n_segments, *, margin=2e-3):
    """Compare the minimiser's verdicts with the analytic core, point by point (flat batch).

    Returns ``(decided, agree)``: ``decided`` where both claim success and the analytic core can
    decide the claim away from its own resolution: every shape solve of its 65-point s0 scan
    ok, and the point farther than ``margin + 0.1 (w/N)^2`` rad from the boundary that decides
    the claim (the second term covers the O(h^2) shift between discrete and exact energies:
    measured 7.5e-3 rad at w = 5, N = 16, where the bound gives 1.2e-2); ``agree`` where the
    claim is confirmed. Claims: P1/P2 at s0* -- a stable, valid analytic equilibrium within 0.05
    of s0* (disagreement only if there is none and theta_eq(s0*) is off theta by more than the
    band); F -- theta_shape > pi/2 + Omega; C/U -- theta_shape < theta_eq(0+). Only meshes that
    resolve the elastic length are judged (w / N <= 1, a segment per boundary-layer width 1/w):
    beyond it the O(h^2) bound does not apply, and the floppy-hair core now decides points such
    as w = 50 at N = 16, where the old core's scan saturated."""
    B = np.asarray(res.state).size
    state = np.asarray(res.state).ravel()
    s0m = np.asarray(res.s0).ravel()
    conv = np.asarray(res.converged).ravel()
    flat = jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, float), (B,)), params)
    from jaxhair.params import wetting_angles

    th_shape = np.asarray(wetting_angles(scene, flat)[0])
    om = np.asarray(flat.omega) if scene.tilted else np.zeros(B)
    band = margin + 0.1 * (np.asarray(flat.w) / n_segments) ** 2
    grid = jnp.linspace(0.0, 1.0, 65)
    pg = jax.tree.map(lambda a: a[:, None], flat)
    teq = np.asarray(an.theta_eq(scene, pg, jnp.broadcast_to(grid, (B, 65))))
    scan_ok = np.all(np.isfinite(teq), axis=1)
    eq = an.equilibria(scene, flat)
    valid_stable = np.asarray(eq.valid & eq.stable)
    touching = np.asarray(eq.touching).any(axis=1)
    t_at = np.asarray(an.theta_eq(scene, flat, jnp.asarray(s0m)))
    decided = np.zeros(B, bool)
    agree = np.zeros(B, bool)
    for i in np.flatnonzero(conv):
        st = int(state[i])
        if st in (mm.STATE_P1, mm.STATE_P2):
            near = np.abs(np.asarray(eq.s0)[i] - s0m[i]) < 0.05
            if np.any(near & valid_stable[i]):
                decided[i] = agree[i] = True
            elif scan_ok[i] and not touching[i] and np.isfinite(t_at[i]):
                slopes = np.asarray(eq.dtheta_ds0)[i]
                fold = np.any(near & np.isfinite(slopes) & (np.abs(slopes) < band[i]))
                # no stable exact equilibrium near s0*: a contradiction unless s0* is within
                # the band of being stationary (or of a fold)
                decided[i] = (abs(t_at[i] - th_shape[i]) > band[i]) and not fold
        elif st == mm.STATE_F:
            gap = th_shape[i] - (0.5 * math.pi + om[i])
            if abs(gap) > band[i]:
                decided[i], agree[i] = True, gap > 0
        elif st in (mm.STATE_C, mm.STATE_U):
            if not np.isfinite(teq[i, 0]):
                continue
            gap = teq[i, 0] - th_shape[i]
            if abs(gap) > band[i]:
                decided[i], agree[i] = True, gap > 0
    resolved = np.asarray(flat.w).ravel() / n_segments <= 1.0
    return decided & resolved, agree


def minimiser_points(state, quick):
    ths = (1.0, 30.0, 60.0, 89.0, 91.0, 120.0, 150.0, 179.0)
    ws = (1e-3, 1e-2, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
    Ds = (0.05, 0.5, 2.0, 100.0)
    oms = (-30.0, 0.0, 30.0) if state == "P1" else (0.0,)
    s0s = (0.5,) if quick else (0.1, 0.5, 0.9)
    return np.array(list(itertools.product(ths, ws, Ds, oms, s0s)), float)


def minimiser_check(state, pts, n_segments, options=None):
    """Run the batch; per point (flagged, unflagged, decided, agree) and the result."""
    scene = Scene(state, tilted=state == "P1")
    om = pts[:, 3] * DEG if state == "P1" else 0.0 * pts[:, 3]
    p = HairParams(
        *(jnp.asarray(x) for x in (pts[:, 0] * DEG, pts[:, 1], pts[:, 2], om)), jnp.zeros(len(pts))
    )
    mesh = dd.mesh(n_segments)
    opt = mm.SolverOptions() if options is None else options
    res = mm.minimise(scene, p, mesh, s0=jnp.asarray(pts[:, 4]), options=opt)
    conv = np.asarray(res.converged)
    fields = ("energy", "s0", "alpha", "psi0", "psi_tip", "x_tip", "grad_norm")
    finite = np.all([np.isfinite(np.asarray(getattr(res, f))) for f in fields], axis=0)
    finite &= np.all(np.isfinite(np.asarray(res.psi)), axis=1)
    grad_e = jax.grad(dd.energy, argnums=3)
    grad = jax.vmap(grad_e, in_axes=(None, 0, None, 0))(scene, p, mesh, res.y)
    finite_g = np.all(np.isfinite(np.asarray(grad)), axis=1)
    # a P1 whose tip reaches the next hair (x_tip >= D) is outside the model: analytic.equilibria
    # flags it as touching; the minimiser reports it as a valid state (see EXTREMES.md)
    p1_touch = (state == "P1") & (np.asarray(res.x_tip) >= pts[:, 2])
    decided, agree = verdicts(scene, p, res, n_segments)
    unflagged = conv & (~finite | ~finite_g | (np.asarray(res.grad_norm) > opt.gtol))
    unflagged |= conv & decided & ~agree
    known = np.array([mm.failure_reason(c) for c in np.asarray(res.failure)])
    flagged = (
        ~conv
        & (np.asarray(res.failure) != mm.OK)
        & ~np.char.startswith(known.astype(str), "unknown")
    )
    unflagged |= ~conv & ~flagged  # not converged but no failure code: silent
    return dict(
        flagged=flagged,
        unflagged=unflagged,
        decided=decided,
        agree=agree,
        p1_touch=conv & p1_touch,
        res=res,
    )


def section_minimiser(quick, ns=None):
    out = {}
    if ns is None:
        ns = (8, 32, 128, 1024) if not quick else (8, 32)
    for state in ("P1", "P2"):
        pts = minimiser_points(state, quick)
        for n in ns:
            t0 = time.perf_counter()
            sel = pts if n <= 128 else pts[pts[:, 1] >= 0.5]  # N = 1024: a cheaper subset
            r = minimiser_check(state, sel, n)
            dt = time.perf_counter() - t0
            labels = region_of(sel[:, 0], sel[:, 1], sel[:, 2])
            table = rate_table(labels, r["flagged"], r["unflagged"])
            print_table(
                f"minimiser, {state}, N = {n} ({len(sel)} points, {dt:.0f} s incl. "
                "compile and the analytic verdicts)",
                table,
            )
            res = r["res"]
            fails = {
                mm.failure_reason(c): int(np.sum(np.asarray(res.failure) == c))
                for c in np.unique(np.asarray(res.failure))
                if c
            }
            log(f"states: {mm.summary(res)}")
            log(f"failure codes: {fails}")
            log(
                f"verdicts decided by the analytic core: {int(r['decided'].sum())}, "
                f"agreeing: {int((r['decided'] & r['agree']).sum())}"
            )
            log(
                f"converged P1 with x_tip >= D (touching, not flagged by the minimiser): "
                f"{int(r['p1_touch'].sum())}"
            )
            bad = np.flatnonzero(r["unflagged"])
            for i in bad[:5]:
                log(
                    "  UNFLAGGED",
                    sel[i].tolist(),
                    mm.state_name(int(res.state[i])),
                    float(res.s0[i]),
                )
            out[f"{state}/N={n}"] = {
                "table": table,
                "failures": fails,
                "decided": int(r["decided"].sum()),
                "agree": int((r["decided"] & r["agree"]).sum()),
                "p1_touch": int(r["p1_touch"].sum()),
            }
    return out


# ---------------------------------------------------------------- section 3: float32

F32_N = 32


def _f32_inputs():
    rng = np.random.default_rng(7)
    n = 200
    return {
        "w": rng.uniform(0.3, 3.0, n),
        "s0": rng.uniform(0.05, 0.95, n),
        "theta": rng.uniform(60.0, 120.0, n) * DEG,
        "eq_theta": rng.uniform(60.0, 120.0, 100) * DEG,
        "eq_w": rng.uniform(0.3, 3.0, 100),
        # F end (s0 = 1, straight hair): theta = 90 deg + delta, the Hessian's smallest
        # eigenvalue -> 0 with delta (F loses stability at 90 deg)
        "delta": np.concatenate([-np.geomspace(1e-1, 1e-8, 15), np.geomspace(1e-8, 1e-1, 15)]),
    }


def _hessians(scene, mesh, p, Y):
    def one(y, q):
        return jax.hessian(dd.energy, argnums=3)(scene, q, mesh, y)

    B = Y.shape[0]
    p = jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, Y.dtype), (B,)), p)
    H = np.asarray(jax.vmap(one)(Y, p), float)
    return np.linalg.eigvalsh(H)[:, 0], np.max(np.abs(H), axis=(1, 2))


def float32_child(path):
    """Runs with x64 off: everything below is float32. Reads inputs from ``path``, writes
    results beside it."""
    with np.load(path) as f:
        inp = {k: f[k] for k in f.files}
    scene = Scene("P1")
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    p = HairParams(f32(inp["theta"]), f32(inp["w"]), 2.0)
    out = {
        "teq": np.asarray(an.theta_eq(scene, p, f32(inp["s0"]))),
        "F": np.asarray(an.free_energy(scene, p, f32(inp["s0"]))),
        "dtype": str(an.free_energy(scene, p, f32(inp["s0"])).dtype),
    }
    eq = an.equilibria(scene, HairParams(f32(inp["eq_theta"]), f32(inp["eq_w"]), 2.0))
    out.update(
        eq_s0=np.asarray(eq.s0),
        eq_slope=np.asarray(eq.dtheta_ds0),
        eq_stable=np.asarray(eq.stable),
        eq_valid=np.asarray(eq.valid),
    )
    mesh = dd.mesh(F32_N)
    pm = HairParams(f32(inp["eq_theta"]), f32(inp["eq_w"]), 2.0)
    for name, opt in (
        ("default", mm.SolverOptions()),
        ("loose", mm.SolverOptions(gtol=1e-4, f_noise=1e-6)),
    ):
        r = mm.minimise(scene, pm, mesh, options=opt)
        out[f"min_{name}_energy"] = np.asarray(r.energy)
        out[f"min_{name}_s0"] = np.asarray(r.s0)
        out[f"min_{name}_failure"] = np.asarray(r.failure)
        out[f"min_{name}_state"] = np.asarray(r.state)
    # Hessians at the float64 minima (rounded to float32) and at the F end
    pY = HairParams(f32(inp["h_theta"]), f32(inp["h_w"]), f32(inp["h_D"]))
    out["h_eig"], out["h_max"] = _hessians(scene, mesh, pY, f32(inp["h_y"]))
    nd = len(inp["delta"])
    pF = HairParams(f32(math.pi / 2 + inp["delta"]), jnp.full(nd, 0.5, jnp.float32), 2.0)
    yF = jnp.zeros((nd, mesh.n_vars), jnp.float32).at[:, 0].set(math.pi / 2)
    out["f_eig"], out["f_max"] = _hessians(scene, mesh, pF, yF)
    np.savez(Path(path).with_name("out.npz"), **out)


def f32_rounded_inputs():
    """The float32 sample, rounded to float32: the child sees exactly these values, so the
    float64 side is computed on them too."""
    inp = _f32_inputs()
    for k in ("w", "s0", "theta", "eq_theta", "eq_w"):
        inp[k] = inp[k].astype(np.float32).astype(np.float64)
    return inp


def run_float32_child(inp):
    """float64 minima for the Hessian comparison (P1 interior minima and end states, N = F32_N),
    then the float32 child (JAX_ENABLE_X64=0) on ``inp``, which gains the ``h_*`` inputs.
    Returns the child's outputs, the float64 minimiser result and its converged mask."""
    scene = Scene("P1")
    mesh = dd.mesh(F32_N)
    pm = HairParams(jnp.asarray(inp["eq_theta"]), jnp.asarray(inp["eq_w"]), 2.0)
    r64 = mm.minimise(scene, pm, mesh)
    conv = np.asarray(r64.converged)
    y = np.asarray(r64.y)[conv]
    inp.update(
        h_theta=inp["eq_theta"][conv],
        h_w=inp["eq_w"][conv],
        h_D=np.full(conv.sum(), 2.0),
        h_y=y.astype(np.float32).astype(np.float64),
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "in.npz"
        np.savez(path, **inp)
        env = dict(os.environ, JAX_ENABLE_X64="0")
        subprocess.run(
            [sys.executable, __file__, "--float32-child", str(path)], check=True, env=env
        )
        with np.load(Path(tmp) / "out.npz") as f:
            o = {k: f[k] for k in f.files}
    return o, r64, conv


def section_float32():
    inp = f32_rounded_inputs()
    o, r64, conv = run_float32_child(inp)
    scene = Scene("P1")
    mesh = dd.mesh(F32_N)
    pm = HairParams(jnp.asarray(inp["eq_theta"]), jnp.asarray(inp["eq_w"]), 2.0)
    p = HairParams(jnp.asarray(inp["theta"]), jnp.asarray(inp["w"]), 2.0)
    teq = np.asarray(an.theta_eq(scene, p, jnp.asarray(inp["s0"])))
    F = np.asarray(an.free_energy(scene, p, jnp.asarray(inp["s0"])))
    res = {"child_dtype": str(o["dtype"])}
    res["theta_eq_max_abs_err_rad"] = float(np.nanmax(np.abs(o["teq"] - teq)))
    res["F_max_abs_err"] = float(np.nanmax(np.abs(o["F"] - F)))
    res["F_median_abs_err"] = float(np.nanmedian(np.abs(o["F"] - F)))
    res["nan_32_not_64"] = int(np.sum(np.isnan(o["F"]) & ~np.isnan(F)))
    eq = an.equilibria(scene, pm)
    v64 = np.asarray(eq.valid)
    v32 = o["eq_valid"]
    both = v64 & v32
    res["eq_slot_count_disagree"] = int(np.sum(v64.sum(1) != v32.sum(1)))
    res["eq_s0_max_abs_err"] = float(np.max(np.abs(o["eq_s0"][both] - np.asarray(eq.s0)[both])))
    sl64 = np.asarray(eq.dtheta_ds0)[both]
    sl32 = o["eq_slope"][both]
    res["eq_slope_max_abs_err"] = float(np.max(np.abs(sl32 - sl64)))
    res["eq_slope_max_rel_err"] = float(
        np.max(np.abs(sl32 - sl64) / np.maximum(np.abs(sl64), 1e-300))
    )
    res["eq_stable_disagree"] = int(np.sum(o["eq_stable"][both] != np.asarray(eq.stable)[both]))
    res["eq_min_abs_slope"] = float(np.min(np.abs(sl64)))
    e64 = np.asarray(r64.energy)
    for name in ("default", "loose"):
        fc = o[f"min_{name}_failure"]
        ok32 = (fc == 0) & conv
        res[f"min_{name}_converged"] = int(np.sum(fc == 0))
        res[f"min_{name}_failures"] = {
            mm.failure_reason(c): int(np.sum(fc == c)) for c in np.unique(fc) if c
        }
        if ok32.any():
            res[f"min_{name}_energy_max_abs_err"] = float(
                np.max(np.abs(o[f"min_{name}_energy"][ok32] - e64[ok32]))
            )
            res[f"min_{name}_s0_max_abs_err"] = float(
                np.max(np.abs(o[f"min_{name}_s0"][ok32] - np.asarray(r64.s0)[ok32]))
            )
            res[f"min_{name}_state_disagree"] = int(
                np.sum(o[f"min_{name}_state"][ok32] != np.asarray(r64.state)[ok32])
            )
    # Hessian smallest eigenvalue: float32 against float64 at the same points
    pY = HairParams(jnp.asarray(inp["h_theta"]), jnp.asarray(inp["h_w"]), 2.0)
    e64h, m64h = _hessians(scene, mesh, pY, jnp.asarray(inp["h_y"]))
    eps32 = float(np.finfo(np.float32).eps)
    band = np.abs(o["h_eig"] - e64h) / (eps32 * m64h)
    res["hess_minima_points"] = int(len(e64h))
    res["hess_minima_band_max"] = float(np.max(band))
    res["hess_minima_band_median"] = float(np.median(band))
    res["hess_minima_min_rel_eig"] = float(np.min(e64h / m64h))
    nd = len(inp["delta"])
    pF = HairParams(jnp.asarray(math.pi / 2 + inp["delta"]), jnp.full(nd, 0.5), 2.0)
    yF = jnp.zeros((nd, mesh.n_vars)).at[:, 0].set(math.pi / 2)
    eF, mF = _hessians(scene, mesh, pF, yF)
    bandF = np.abs(o["f_eig"] - eF) / (eps32 * mF)
    wrong = np.sign(o["f_eig"]) != np.sign(eF)
    res["hess_F_band_max"] = float(np.max(bandF))
    res["hess_F_rows"] = [
        [float(d / DEG), float(a), float(b), float(b / m), bool(x)]
        for d, a, b, m, x in zip(inp["delta"], o["f_eig"], eF, mF, wrong, strict=True)
    ]
    res["hess_F_sign_wrong_max_rel_eig"] = (
        float(np.max(np.abs(eF[wrong] / mF[wrong]))) if wrong.any() else 0.0
    )
    res["hess_F_sign_right_min_rel_eig"] = float(np.min(np.abs(eF[~wrong] / mF[~wrong])))
    log("\n### float32 against float64\n")
    for k, v in res.items():
        if k != "hess_F_rows":
            log(f"- {k}: {v}")
    log("\nF end (s0 = 1), w = 0.5, N = 32: theta = 90 deg + delta; smallest Hessian eigenvalue")
    log("| delta (deg) | float32 | float64 | float64 / max abs(H) | float32 sign wrong |")
    log("| --- | --- | --- | --- | --- |")
    for row in res["hess_F_rows"]:
        log(f"| {row[0]:.3g} | {row[1]:.3g} | {row[2]:.3g} | {row[3]:.2e} | {row[4]} |")
    return res


# ---------------------------------------------------------------- main


def machine():
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import jaxlib
    import scipy

    return {
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "load_average": os.getloadavg(),
    }


def main():
    runtime.configure()  # synchronous CPU dispatch (jax-ml/jax#25861) and the compile cache
    if CHILD:
        float32_child(sys.argv[sys.argv.index("--float32-child") + 1])
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller grids, N = 8 and 32 only")
    ap.add_argument("--float32", action="store_true", help="run only the float32 section")
    ap.add_argument("--out", default=str(Path(__file__).parent))
    ap.add_argument("--skip-analytic", action="store_true", help="minimiser section only")
    ap.add_argument("--ns", default=None, help="comma-separated segment counts, e.g. 32,1024")
    args = ap.parse_args()
    info = machine()
    log(f"machine: {info}")
    out = {"machine": info, "command": " ".join(["python"] + sys.argv)}
    t0 = time.perf_counter()
    if args.float32:
        out["float32"] = section_float32()
        name = "extremes_float32.json"
    else:
        if not args.skip_analytic:
            out["analytic"] = section_analytic(args.quick)
        ns = None if args.ns is None else tuple(int(x) for x in args.ns.split(","))
        out["minimiser"] = section_minimiser(args.quick, ns)
        name = "extremes_quick.json" if args.quick else "extremes.json"
        if args.skip_analytic:
            name = name.replace(".json", "_minimiser.json")
    out["wall_s"] = time.perf_counter() - t0
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / name).write_text(json.dumps(out, indent=1, default=str))
    log(f"\nwrote {Path(args.out) / name} in {out['wall_s']:.0f} s")


if __name__ == "__main__":
    main()
