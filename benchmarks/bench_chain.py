"""Stability of the periodic P1 and P2 states against perturbations of every wavelength along a
chain of independently bending hairs (paper, end of Sec. Singlets), D/L = 2.

Prints: the P1 band where the state is stable with periodicity enforced (k = 0) but unstable at
k != 0, per w (its edges in s0 and theta, its width, its distance from the analytic fold), its
N-convergence, the w where it closes and so how far it extends along the fold, a wavenumber scan
justifying the k = 0 / k = pi edge path, dense chains of M = 2..32 hairs, the doublet against the
same perturbations, and timings.

    cd /work/main && .venv/bin/python benchmarks/bench_chain.py            # full (~10 min)
    cd /work/main && .venv/bin/python benchmarks/bench_chain.py --quick    # N = 16, 32 only
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from functools import partial

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxhair import boundaries  # noqa: E402
from jaxhair import chain as ch  # noqa: E402
from jaxhair.params import HairParams, Scene  # noqa: E402

D = 2.0
W0 = 1.0 / math.sqrt(D)
W_BAND = np.array([0.71, 0.72, 0.73, 0.75, 0.78, 0.80, 0.82, 0.84, 0.86, 0.88, 0.90, 1.0, 1.2, 1.5])


def params(w, theta=0.0, P=None):
    """Batched 2D parameters at D/L = 2 (vertical roots), with Laplace pressure P if given."""
    w = jnp.asarray(w, float)
    theta = jnp.broadcast_to(jnp.asarray(theta, float), w.shape)
    if P is None:
        return HairParams(theta, w, jnp.full_like(w, D))
    zero = jnp.zeros_like(w)
    return HairParams(theta, w, jnp.full_like(w, D), zero, zero, jnp.full_like(w, P))


def first_crossings(spec, w, lo, hi, n=16, rounds=5, P=None):
    """Per w, the first s0 in [lo, hi] (from below) where lam_0 (which=1) or lam_pi (which=2)
    turns negative, by multisection on the edge path. Both functions in one batched call
    (``P``: Laplace pressure, for a spec built with pressure=True)."""
    nw = len(w)
    lo = np.tile(np.asarray(lo, float), (2, 1))
    hi = np.tile(np.asarray(hi, float), (2, 1))
    t = np.linspace(0.0, 1.0, n)
    for _ in range(rounds):
        s = lo[..., None] + (hi - lo)[..., None] * t  # (2, nw, n)
        ww = np.broadcast_to(np.asarray(w)[None, :, None], s.shape)
        out = ch.edges_at_contact(spec, params(ww.ravel(), P=P), jnp.asarray(s.ravel()))
        lam = np.stack([np.asarray(out[1]), np.asarray(out[2])]).reshape(2, 2, nw, n)
        v = np.stack([lam[0, 0], lam[1, 1]])  # lam_0 on the first set, lam_pi on the second
        i = np.maximum(np.argmax(v < 0, axis=-1), 1)
        idx = np.indices(i.shape)
        lo, hi = s[idx[0], idx[1], i - 1], s[idx[0], idx[1], i]
    s = 0.5 * (lo + hi)
    out = ch.edges_at_contact(spec, params(np.tile(w, 2), P=P), jnp.asarray(s.ravel()))
    theta = np.degrees(np.asarray(out[0])).reshape(2, nw)
    margin = np.degrees(np.asarray(out[3])).reshape(2, nw)
    return s, theta, margin


def band_table(n_lower, n_upper, w, fold, label):
    spec = ch.p1_spec(n_lower, n_upper)
    t0 = time.perf_counter()
    s, th, margin = first_crossings(spec, w, np.full(len(w), 0.3), np.full(len(w), 0.9999))
    dt = time.perf_counter() - t0
    print(f"\n[{label}] N = {n_lower + n_upper} (n_lower={n_lower}, n_upper={n_upper}), {dt:.1f} s")
    print(
        "   w     s0_fold(an)  s0_fold(k=0)  s0_edge(k=pi)  theta_fold(an)  theta_fold(k=0)"
        "  theta_edge(k=pi)  width[deg]   width_s0   pin[deg]"
    )
    for i, wi in enumerate(w):
        width = th[0, i] - th[1, i]
        ds = s[0, i] - s[1, i]
        print(
            f"  {wi:.3f}   {float(fold.s0[i]):.6f}     {s[0, i]:.6f}      {s[1, i]:.6f}"
            f"      {math.degrees(float(fold.theta[i])):10.5f}      {th[0, i]:10.5f}"
            f"       {th[1, i]:10.5f}     {width if ds > 0 else 0.0:9.2e}  {ds:+.2e}"
            f"   {margin[1, i]:+.3f}"
        )
    return s, th


def closing_w(spec, lo=0.80, hi=0.95, n=13, rounds=3):
    """w* where the band closes: s0_fold - s0_edge(pi) changes sign (k = pi first crosses zero on
    the unstable branch for w > w*)."""
    for _ in range(rounds):
        w = np.linspace(lo, hi, n)
        s, _, _ = first_crossings(spec, w, np.full(n, 0.3), np.full(n, 0.9999))
        d = s[0] - s[1]
        i = int(np.argmax(d <= 0))
        lo, hi = w[max(i - 1, 0)], w[i]
    return 0.5 * (lo + hi)


def k_scan(spec, w, s0, n_k=33):
    pol, st = ch.stability_at_contact(spec, params(w), jnp.asarray(s0), ch.wavenumbers(n_k))
    return pol, st


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="N = 16 and 32 only")
    args = ap.parse_args()
    print(f"python {platform.python_version()}, jax {jax.__version__}, numpy {np.__version__}")
    print(f"nproc {os.cpu_count()}, cpu {_cpu_model()}")
    print(f"D/L = {D}, critical point w0 = 1/sqrt(D) = {W0:.6f}, theta = 90 deg")
    fold = boundaries.fold_curve(Scene("P1"), jnp.asarray(W_BAND), D)

    # ---- P1 band: stable at k = 0, unstable at k = pi, per w and per mesh
    meshes = [(8, 8, "N16"), (16, 16, "N32"), (24, 8, "N32 skewed")]
    if not args.quick:
        meshes.append((32, 32, "N64"))
    results = {}
    for n_lo, n_up, label in meshes:
        results[label] = band_table(n_lo, n_up, W_BAND, fold, label)

    labels = [m[2] for m in meshes]
    print("\nN-convergence of the band width [deg] (theta_fold(k=0) - theta_edge(k=pi)):")
    print("   w    " + "".join(f"{lab:>14s}" for lab in labels))
    for i, wi in enumerate(W_BAND):
        row = []
        for lab in labels:
            s, th = results[lab]
            row.append(th[0, i] - th[1, i] if s[0, i] > s[1, i] else 0.0)
        print(f"  {wi:.3f}" + "".join(f"{v:14.3e}" for v in row))

    # ---- where the band closes, and its extent along the fold
    spec32 = ch.p1_spec(16, 16)
    t0 = time.perf_counter()
    w_star = closing_w(spec32)
    f_star = boundaries.fold_curve(Scene("P1"), jnp.asarray([w_star]), D)
    th_star = math.degrees(float(f_star.theta[0]))
    print(f"\nband closes at w* = {w_star:.4f} (N = 32, {time.perf_counter() - t0:.1f} s);")
    print(
        f"fold there: theta = {th_star:.4f} deg, s0 = {float(f_star.s0[0]):.4f}. The unstable"
        f" region runs along the fold from the critical point (90 deg, w0 = {W0:.4f}) to"
        f" ({th_star:.3f} deg, w*): an extent of {th_star - 90.0:.3f} deg in theta."
    )
    s32, th32 = results["N32"]
    widths = np.where(s32[0] > s32[1], th32[0] - th32[1], 0.0)
    j = int(np.argmax(widths))
    print(
        f"widest (N = 32): {widths[j]:.2e} deg at w = {W_BAND[j]:.2f} "
        f"(s0 from {s32[1, j]:.4f} to {s32[0, j]:.4f})"
    )

    # ---- wavenumber scans: the smallest eigenvalue over k sits at k = 0 or k = pi
    print("\nfull Bloch scans (33 k in [0, pi], N = 32): argmin over k of the lowest eigenvalue")
    ws, ss = [], []
    for i, wi in enumerate(W_BAND):
        s_band = s32[:, i]
        for s in (s_band[1] - 0.02, s_band[1] - 0.002, 0.5 * (s_band[0] + s_band[1])):
            if 0.0 < s < 1.0:
                ws.append(wi)
                ss.append(s)
    pol, st = k_scan(spec32, np.asarray(ws), np.asarray(ss))
    lam_k = np.asarray(st.lam_k)
    n_end = 0
    for i in range(len(ws)):
        am = int(np.argmin(lam_k[i]))
        mono = np.all(np.diff(lam_k[i]) <= 1e-12) or np.all(np.diff(lam_k[i]) >= -1e-12)
        n_end += am in (0, lam_k.shape[1] - 1)
        print(
            f"  w={ws[i]:.3f} s0={ss[i]:.5f} theta={math.degrees(float(pol.theta[i])):9.5f}"
            f"  lam(0)={lam_k[i, 0]:+.3e} lam(pi)={lam_k[i, -1]:+.3e} argmin k="
            f"{float(st.k_min[i]):.3f} monotone={bool(mono)}  {ch.verdict(_pick(st, i))}"
        )
    print(f"  argmin at an end of [0, pi] in {n_end}/{len(ws)} states")

    # ---- constant-w lines: the smallest eigenvalue against theta
    for wi in (0.75, 0.80):
        s = np.linspace(0.80, 0.97, 18)
        pol, st = k_scan(spec32, np.full(s.shape, wi), s, n_k=9)
        print(f"\nline w = {wi}: theta, lam(k=0), min over k, argmin k, verdict (N = 32)")
        for i in range(len(s)):
            print(
                f"  s0={s[i]:.3f} theta={math.degrees(float(pol.theta[i])):9.5f}"
                f" lam0={float(st.lam_k0[i]):+.4e} lam_min={float(st.lam_min[i]):+.4e}"
                f" k={float(st.k_min[i]):.3f}  {ch.verdict(_pick(st, i))}"
            )

    # ---- dense chains of M hairs at a point in the band
    spec16 = ch.p1_spec(8, 8)
    s16, th16 = results["N16"]
    iw = int(np.where(W_BAND == 0.80)[0][0])
    s_in = 0.5 * (s16[0, iw] + s16[1, iw])
    pol, st = k_scan(spec16, np.asarray([0.80]), np.asarray([s_in]))
    p_in = params(jnp.asarray(0.80), pol.theta[0])
    print(
        f"\ndense chains at w = 0.80, s0 = {s_in:.5f} (in the band), theta = "
        f"{math.degrees(float(pol.theta[0])):.5f} deg, N = 16:"
    )
    print("   M   lowest eigenvalue (dense)   min over Bloch k = 2 pi j/M   time[s]")
    for m in (1, 2, 3, 4, 5, 8, 16, 32):
        t0 = time.perf_counter()
        xc = ch.replicate(pol.x[0], m)
        lam_dense = float(np.linalg.eigvalsh(np.asarray(ch.chain_hessian(xc, spec16, p_in)))[0])
        lam_bloch = float(
            jnp.min(ch.bloch_spectrum(pol.x[0], spec16, p_in, ch.chain_wavenumbers(m))[:, 0])
        )
        print(
            f"  {m:3d}   {lam_dense:+.6e}             {lam_bloch:+.6e}        "
            f"{time.perf_counter() - t0:6.2f}"
        )

    # ---- the doublet against the same perturbations
    doublet()

    # ---- timings
    timings()


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _pick(tree, i):
    return jax.tree_util.tree_map(lambda a: a[i], tree)


def doublet():
    print("\nDoublet P2 (cell of 2 hairs, Bloch k per cell), N = 32 per hair:")
    spec = ch.p2_spec(16, 16)
    w_list = np.array([0.8, 1.0, 1.5, 2.0, 3.0])
    fold = boundaries.fold_curve(Scene("P2"), jnp.asarray(w_list), D)
    for i, wi in enumerate(w_list):
        s_f = float(fold.s0[i])
        s = np.concatenate([np.linspace(0.02, min(s_f, 0.98), 12), [s_f + 0.01, s_f + 0.05]])
        s = s[s < 0.995]
        pol, st = ch.stability_at_contact(
            spec, params(np.full(s.shape, wi)), jnp.asarray(s), ch.wavenumbers(17)
        )
        p_w = params(wi)
        geo_tip = jax.vmap(lambda x, p_w=p_w: ch.geometry(x, spec, p_w)[0].x[-1])(pol.x)
        touching = 2.0 * np.asarray(geo_tip) >= D
        lam_k = np.asarray(st.lam_k)
        print(
            f"  w = {wi}: analytic P2 fold s0 = {s_f:.4f}, theta = "
            f"{math.degrees(float(fold.theta[i])):.4f} deg"
        )
        for j in range(len(s)):
            print(
                f"    s0={s[j]:.4f} theta={math.degrees(float(pol.theta[j])):9.4f}"
                f" lam0={lam_k[j, 0]:+.4e} lam_pi={lam_k[j, -1]:+.4e}"
                f" min={float(st.lam_min[j]):+.4e} at k={float(st.k_min[j]):.3f}"
                f" pin={math.degrees(float(st.pin_margin[j])):+.2f}deg"
                f"{' TOUCHING' if touching[j] else ''}  {ch.verdict(_pick(st, j))}"
            )
        # where min over k crosses zero, against the analytic fold
        lo, hi = 0.02, min(s_f + 0.1, 0.99)
        for _ in range(4):
            ss = np.linspace(lo, hi, 16)
            _, st2 = ch.stability_at_contact(
                spec, params(np.full(ss.shape, wi)), jnp.asarray(ss), ch.wavenumbers(17)
            )
            v = np.asarray(st2.lam_min)
            k = max(int(np.argmax(v < 0)), 1)
            lo, hi = ss[k - 1], ss[k]
        print(
            f"    min over k crosses zero at s0 = {0.5 * (lo + hi):.5f} (analytic fold {s_f:.5f})"
        )


def timings():
    print("\ntimings after compilation (batch of 64 states, w = 0.8, s0 in [0.80, 0.95]):")
    for n_lo, n_up in ((8, 8), (16, 16), (32, 32)):
        spec = ch.p1_spec(n_lo, n_up)
        s = jnp.linspace(0.80, 0.95, 64)
        p = params(jnp.full((64,), 0.8))
        for name, fun in (
            ("edges (k=0, pi)", partial(ch.edges_at_contact, spec, p, s)),
            ("17 k", partial(ch.stability_at_contact, spec, p, s, ch.wavenumbers(17))),
        ):
            t0 = time.perf_counter()
            jax.block_until_ready(fun())
            t1 = time.perf_counter()
            jax.block_until_ready(fun())
            t2 = time.perf_counter()
            print(
                f"  N = {n_lo + n_up:3d} {name:16s}: compile+run {t1 - t0:6.2f} s,"
                f" run {1e3 * (t2 - t1) / 64:7.2f} ms/state"
            )


if __name__ == "__main__":
    main()
