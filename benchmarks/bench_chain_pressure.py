"""The chain of hairs under a Laplace pressure (issue 12): the critical point's w, whether P1
keeps its stability against every wavelength, and which wavelength buckles F first. D/L = 2.

Prints, all from `jaxhair.chain` with `pressure=True` specs (midpoint rule):

1. the critical point under pressure (`chain.pressure_critical_point`) for P in -0.2 .. 0.4,
   Omega = 0 and 5 deg, its N-convergence, and its theta against the paper's 90 + beta + Omega;
2. the P1 band (stable with periodicity enforced, k = 0, but unstable at k = pi) at
   P = 0, 0.05, 0.1, 0.2: its edges per w, its width in theta (all of it, and its pinned part),
   the w where it closes, a wavenumber scan justifying the k = 0 / k = pi edge path, and dense
   chains of M hairs against the Bloch spectra;
3. the straight F chain (Omega = 0): the w where each Bloch wavenumber k loses stability, k = 0
   against Euler's w_B, and the buckled uniform F above w_B against every k;
4. timings of the edge path with and without the pressure terms, side by side.

    cd /work/main && .venv/bin/python benchmarks/bench_chain_pressure.py            # ~3 min
    cd /work/main && .venv/bin/python benchmarks/bench_chain_pressure.py --quick    # no N = 64
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import jax

jax.config.update("jax_enable_x64", True)

import bench_chain as bc  # noqa: E402  (same folder: the zero-pressure band's edge path)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxhair import chain as ch  # noqa: E402
from jaxhair import laplace  # noqa: E402
from jaxhair.params import HairParams  # noqa: E402

D = bc.D
PRESSURES = (0.0, 0.05, 0.1, 0.2)
W_OFFSETS = np.array([0.002, 0.01, 0.03, 0.06, 0.1, 0.15, 0.2, 0.3, 0.5, 0.8])


def critical_points(quick):
    print(
        "\n1. critical point under pressure (w from the discrete singlet, extrapolated to s0 -> 1)"
    )
    meshes = [(8, 8), (16, 16)] + ([] if quick else [(32, 32)])
    print(
        "   P      Omega  "
        + "".join(f"  w_c N={a + b:<3d}" for a, b in meshes)
        + "  theta_c [deg]  90+beta+Omega  found"
    )
    for om_deg in (0.0, 5.0):
        for P in (-0.2, -0.1, 0.0, 0.05, 0.1, 0.2, 0.4):
            cps = [
                ch.pressure_critical_point(P, D, math.radians(om_deg), n_lower=a, n_upper=b)
                for a, b in meshes
            ]
            paper = math.degrees(float(laplace.critical_theta(P, D, math.radians(om_deg))))
            print(
                f"  {P:+.2f}  {om_deg:4.1f}  "
                + "".join(f"  {cp.w:10.6f}" for cp in cps)
                + f"     {math.degrees(cps[-1].theta):9.4f}      {paper:9.4f}"
                + f"     {all(cp.found for cp in cps)}"
            )
    print(f"   zero-pressure closed form 1/sqrt(D) = {1.0 / math.sqrt(D):.6f}")


def _sign_change(spec, w, P, pick, lo, hi, n=16, rounds=5):
    """Per w, the first s0 in [lo, hi] where ``pick(edges_at_contact output)`` changes sign
    (either way), by multisection; returns the s0 and the theta there [deg]. Where it does not
    change sign on the first grid the s0 is ``lo`` if the value is positive there, else ``hi``
    (for the pinning margin: pinned everywhere, or nowhere)."""
    lo, hi = np.full(len(w), lo), np.full(len(w), hi)
    lo0, hi0 = lo.copy(), hi.copy()
    t = np.linspace(0.0, 1.0, n)
    none = np.zeros(len(w), bool)
    for r in range(rounds):
        s = lo[:, None] + (hi - lo)[:, None] * t
        ww = np.broadcast_to(w[:, None], s.shape)
        v = np.asarray(pick(ch.edges_at_contact(spec, bc.params(ww.ravel(), P=P), s.ravel())))
        v = v.reshape(s.shape)
        change = np.sign(v[:, 1:]) != np.sign(v[:, :1])
        if r == 0:
            none = ~change.any(1)
            positive = v[:, 0] > 0
        i = np.where(change.any(1), np.argmax(change, 1) + 1, n - 1)
        lo, hi = s[np.arange(len(w)), i - 1], s[np.arange(len(w)), i]
    s = np.where(none, np.where(positive, lo0, hi0), 0.5 * (lo + hi))
    out = ch.edges_at_contact(spec, bc.params(w, P=P), jnp.asarray(s))
    return s, np.degrees(np.asarray(out[0]))


def p1_band():
    print("\n2. P1 band under pressure: periodic-stable (k = 0) but unstable at k = pi, N = 32")
    spec = ch.p1_spec(16, 16, pressure=True)
    summary = []
    for P in PRESSURES:
        cp = ch.pressure_critical_point(P, D)
        w = cp.w + W_OFFSETS
        t0 = time.perf_counter()
        s, th, margin = bc.first_crossings(
            spec, w, np.full(len(w), 0.3), np.full(len(w), 0.9999), P=P
        )
        # where the Gibbs margin of the tip turns positive along the branch (below: depinned)
        s_pin, th_pin = _sign_change(spec, w, P, lambda o: o[3], 0.3, 0.9999)
        dt = time.perf_counter() - t0
        print(
            f"\n  P = {P}: critical point w_c = {cp.w:.5f}, theta_c = {math.degrees(cp.theta):.4f}"
            f" deg ({dt:.1f} s)"
        )
        print(
            "     w      s0(k=0)   s0(k=pi)  s0(pin=0)   theta(k=0)  theta(k=pi)  width[deg]"
            "  pinned width[deg]  pin at k=pi edge[deg]"
        )
        widths, pinned = [], []
        for i, wi in enumerate(w):
            width = th[0, i] - th[1, i] if s[0, i] > s[1, i] else 0.0
            lower = max(s[1, i], s_pin[i])
            th_lower = th[1, i] if s[1, i] >= s_pin[i] else th_pin[i]
            pw = th[0, i] - th_lower if s[0, i] > lower else 0.0
            widths.append(width)
            pinned.append(pw)
            print(
                f"  {wi:.4f}   {s[0, i]:.5f}   {s[1, i]:.5f}   {s_pin[i]:.5f}   {th[0, i]:10.5f}"
                f"   {th[1, i]:10.5f}   {width:9.3e}      {pw:9.3e}          {margin[1, i]:+.3f}"
            )
        w_star = closing_w(spec, P, cp.w)
        s_f, th_f, _ = bc.first_crossings(spec, np.array([w_star]), [0.3], [0.9999], P=P)
        extent = th_f[0, 0] - math.degrees(cp.theta)
        j = int(np.argmax(pinned))
        print(
            f"  band closes at w* = {w_star:.4f} (fold theta {th_f[0, 0]:.4f} deg): extent"
            f" along the fold {extent:.3f} deg in theta; widest pinned part {pinned[j]:.3e} deg"
            f" at w = {w[j]:.4f}"
        )
        summary.append((P, cp.w, w_star, extent, max(widths), pinned[j], w[j]))
    print(
        "\n  summary:  P    w_c       w*      extent[deg]  max width[deg]"
        "  max pinned width[deg] (at w)"
    )
    for P, wc, ws, ext, mw, pw, wj in summary:
        print(
            f"         {P:4.2f}  {wc:.5f}  {ws:.4f}   {ext:8.3f}     {mw:9.3e}"
            f"       {pw:9.3e} ({wj:.3f})"
        )
    return spec


def closing_w(spec, P, w_c, n=13, rounds=3):
    """w* where the band closes: the k = 0 and k = pi crossings change order (as bench_chain)."""
    lo, hi = w_c + 0.05, w_c + 1.5
    for _ in range(rounds):
        w = np.linspace(lo, hi, n)
        s, _, _ = bc.first_crossings(spec, w, np.full(n, 0.3), np.full(n, 0.9999), P=P)
        d = s[0] - s[1]
        i = int(np.argmax(d <= 0))
        lo, hi = w[max(i - 1, 0)], w[i]
    return 0.5 * (lo + hi)


def band_checks(spec):
    print("\n   k scans (33 k in [0, pi]) inside the band: argmin of the lowest eigenvalue over k")
    n_end, n_all = 0, 0
    for P in PRESSURES[1:]:
        cp = ch.pressure_critical_point(P, D)
        w = cp.w + np.array([0.06, 0.1, 0.2])
        s, _, _ = bc.first_crossings(spec, w, np.full(3, 0.3), np.full(3, 0.9999), P=P)
        s_mid = 0.5 * (s[0] + s[1])
        pol, st = ch.stability_at_contact(
            spec, bc.params(w, P=P), jnp.asarray(s_mid), ch.wavenumbers(33)
        )
        lam = np.asarray(st.lam_k)
        for i in range(3):
            am = int(np.argmin(lam[i]))
            mono = np.all(np.diff(lam[i]) <= 1e-12) or np.all(np.diff(lam[i]) >= -1e-12)
            n_end += am in (0, lam.shape[1] - 1)
            n_all += 1
            print(
                f"   P={P:4.2f} w={w[i]:.4f} s0={s_mid[i]:.5f} lam(0)={lam[i, 0]:+.3e}"
                f" lam(pi)={lam[i, -1]:+.3e} argmin k={float(st.k_min[i]):.3f}"
                f" monotone={bool(mono)}"
                f"  {ch.verdict(bc._pick(st, i))}"
            )
    print(f"   argmin at an end of [0, pi] in {n_end}/{n_all} states")
    # dense chains of M hairs: brute-force Hessian against Bloch, P = 0.1 (N = 16)
    spec16 = ch.p1_spec(8, 8, pressure=True)
    P = 0.1
    w = np.array([ch.pressure_critical_point(P, D).w + 0.1])
    s, _, _ = bc.first_crossings(spec16, w, [0.3], [0.9999], P=P)
    s_in = 0.5 * (s[0, 0] + s[1, 0])
    pol, _ = ch.stability_at_contact(
        spec16, bc.params(w, P=P), jnp.asarray([s_in]), ch.wavenumbers(9)
    )
    p_in = bc.params(jnp.asarray(w[0]), pol.theta[0], P=P)
    print(f"\n   dense chains at P = {P}, w = {w[0]:.4f}, s0 = {s_in:.5f} (in the band), N = 16:")
    print("     M   lowest eigenvalue (dense)   min over Bloch k = 2 pi j/M")
    for m in (1, 2, 3, 4, 6, 8):
        lam_dense = float(
            np.linalg.eigvalsh(
                np.asarray(ch.chain_hessian(ch.replicate(pol.x[0], m), spec16, p_in))
            )[0]
        )
        lam_bloch = float(
            jnp.min(ch.bloch_spectrum(pol.x[0], spec16, p_in, ch.chain_wavenumbers(m))[:, 0])
        )
        print(f"    {m:3d}   {lam_dense:+.9e}            {lam_bloch:+.9e}")


def f_band(quick):
    print("\n3. straight F chain (Omega = 0): the w where Bloch wavenumber k first loses stability")
    k = np.linspace(0.0, math.pi, 9)
    meshes = [16, 32] + ([] if quick else [64])
    for P in (0.05, 0.1, 0.2, 0.4):
        w_b = float(laplace.buckling_w(P, D))
        rows = []
        for n in meshes:
            spec = ch.f_spec(n, pressure=True)
            lo, hi = np.full(k.size, 0.5 * w_b), np.full(k.size, 1.2 * w_b)
            for _ in range(5):
                w = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, 16)
                prm = _f_params(w.ravel(), P)
                # straight hairs: x = 0 is the F state for every w (Omega = 0), so no solve
                lam = jax.vmap(
                    lambda p, spec=spec: ch.bloch_spectrum(jnp.zeros(spec.n_vars), spec, p, k)[:, 0]
                )(prm)
                lam = np.asarray(lam).reshape(k.size, 16, k.size)[
                    np.arange(k.size), :, np.arange(k.size)
                ]
                i = np.maximum(np.argmax(lam < 0, axis=1), 1)
                lo, hi = w[np.arange(k.size), i - 1], w[np.arange(k.size), i]
            rows.append(0.5 * (lo + hi))
        print(f"\n  P = {P}: Euler w_B = {w_b:.5f}")
        print("    k [rad/hair]  " + "".join(f"   w(k) N={n:<3d}" for n in meshes))
        for j in range(k.size):
            print(f"    {k[j]:6.4f}       " + "".join(f"   {r[j]:10.5f}" for r in rows))
        # the buckled uniform F just above w_B, against every k
        spec = ch.f_spec(32, pressure=True)
        w_up = w_b * np.array([1.01, 1.05, 1.2, 1.5])
        pol, st = ch.f_stability(spec, _f_params(w_up, P), jnp.asarray(k))
        for i, wi in enumerate(w_up):
            print(
                f"    buckled uniform F at w = {wi:.4f} (psi_tip exact"
                f" {math.degrees(float(laplace.psi_tip(wi, P, D))):6.2f} deg): lam(0) ="
                f" {float(st.lam_k0[i]):+.3e}, min over k = {float(st.lam_min[i]):+.3e} at k ="
                f" {float(st.k_min[i]):.3f}, |grad| {float(st.grad_norm[i]):.1e}:"
                f" {ch.verdict(bc._pick(st, i))}"
            )


def _f_params(w, P):
    w = jnp.asarray(w, float)
    zero = jnp.zeros_like(w)
    return HairParams(zero + 2.8, w, zero + D, zero, zero, zero + P)


def timings():
    print(
        "\n4. timings after compilation (edge path, batch of 64 states, w = 0.8,"
        " s0 in [0.80, 0.95])"
    )
    s = jnp.linspace(0.80, 0.95, 64)
    for n_lo, n_up in ((8, 8), (16, 16)):
        res = {}
        for pressure in (False, True):
            spec = ch.p1_spec(n_lo, n_up, pressure=pressure)
            p = bc.params(jnp.full((64,), 0.8), P=0.1 if pressure else None)
            jax.block_until_ready(ch.edges_at_contact(spec, p, s))
            best = math.inf
            for _ in range(5):
                t0 = time.perf_counter()
                jax.block_until_ready(ch.edges_at_contact(spec, p, s))
                best = min(best, time.perf_counter() - t0)
            res[pressure] = 1e3 * best / 64
        print(
            f"   N = {n_lo + n_up}: {res[False]:.3f} ms/state without pressure,"
            f" {res[True]:.3f} with (ratio {res[True] / res[False]:.2f}, best of 5)"
        )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="no N = 64 meshes")
    args = ap.parse_args()
    print(f"python {platform.python_version()}, jax {jax.__version__}, numpy {np.__version__}")
    print(f"nproc {os.cpu_count()}, cpu {bc._cpu_model()}, D/L = {D}")
    t0 = time.perf_counter()
    critical_points(args.quick)
    spec = p1_band()
    band_checks(spec)
    f_band(args.quick)
    timings()
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
