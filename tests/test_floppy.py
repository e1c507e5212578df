"""The exact core for floppy hairs (issue 14): m -> 1 without loss of accuracy.

References: mpmath at high precision for the upper-segment elastica (jaxhair.elastica), and
the discrete minimiser (jaxhair.extrapolate, Richardson in N) for the equilibria of the two
command-line examples of the issue, which the old core dropped silently.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np

import jaxhair as jh
from jaxhair import analytic as an
from jaxhair import discrete, extrapolate, stability
from jaxhair.elastica import upper_segment

# (u, v) pairs: u = w (1 - s0) from 0 to 300 (1 - m down to ~1e-270), v = K(m) - u from the
# inflection (0.01) to deep in the m -> 1 regime; z = log(1 - m) + 2u is set from v through
# the m -> 1 relation v ~ ln 4 - z/2 (any z is a valid input; mpmath recomputes v exactly).
_UV = [
    (u, v)
    for u in (0.0, 0.3, 2.0, 10.0, 18.0, 25.0, 60.0, 300.0)
    for v in (0.01, 0.5, 2.0, 5.0, 12.0, 30.0)
]
_UV = [(u, v) for u, v in _UV if 2 * math.log(4) - 2 * v <= 2 * u]
_UPPER = jax.jit(jax.vmap(upper_segment))


def _reference(z, u):
    """v, cd(u|m), k' sd(u|m), arccos(k cd), arccos(k), E(m) - E(am(v)|m) with mpmath, at a
    precision that resolves m = 1 - exp(z - 2u) (digits ~ 40 + log10(1/(1 - m)))."""
    with mp.workdps(int(40 + (2 * u + 100) / 2.3)):
        z, u = mp.mpf(z), mp.mpf(u)
        p = mp.exp(z - 2 * u)
        m = 1 - p
        v = mp.ellipk(m) - u
        k = mp.sqrt(m)
        sn, cn = mp.ellipfun("sn", v, m=m), mp.ellipfun("cn", v, m=m)
        ediff = mp.ellipe(m) - mp.ellipe(mp.asin(sn), m)
        vals = (v, sn, cn, mp.acos(k * sn), mp.atan2(mp.sqrt(p), k), ediff)
        return [float(x) for x in vals]


def test_elastica_matches_mpmath_up_to_m_one():
    """Every upper-segment quantity to <= 2e-14 absolute (<= 1e-13 relative where it is
    O(1)) against mpmath, for 1 - m from 0.5 down to ~1e-270 (float64 m rounds to 1 below
    1e-16). v = K - u carries the absolute rounding of K ~ u (~4 eps u), hence the absolute
    tolerance; the angles and E - E(chi0) enter the energy additively (absolute error)."""
    z = np.array([2 * math.log(4) - 2 * v for _, v in _UV])
    u = np.array([u for u, _ in _UV])
    got = _UPPER(jnp.asarray(z), jnp.asarray(u))
    got = np.stack(
        [np.asarray(getattr(got, f)) for f in ("v", "cd", "kpsd", "join", "tip", "ediff")], 1
    )
    ref = np.array([_reference(zi, ui) for zi, ui in zip(z, u, strict=True)])
    err = np.abs(got - ref)
    tol = 2e-14 + 1e-13 * np.abs(ref)
    assert np.all(err <= tol), (np.max(err / tol), _UV[int(np.argmax(np.max(err / tol, 1)))])


def test_shape_is_smooth_and_exact_through_the_old_saturation_limit():
    """F(s0) is C^1 across w (1 - s0) = 18.7, where float64's m used to round to 1 (the shape
    was NaN past it): the centred difference of F matches dF/ds0 = cos(theta) - cos(theta_eq)
    (PHYSICS.md) to 1e-9: step 1e-6, so rounding adds ~eps |F| / h ~ 1e-10 and the truncation
    h^2 F'''/6 is ~1e-10 for s0 >= 0.05 (measured max 1.3e-10; F''' ~ 2 w^2 near s0 = 0)."""
    scene = jh.Scene("P1")
    w = 50.0
    s0 = jnp.asarray([1 - 15.0 / w, 1 - 18.7 / w, 1 - 22.0 / w, 0.3, 0.05])
    theta = 120 * math.pi / 180
    p = jh.HairParams(theta=theta, w=w, D=2.0)
    h = 1e-6
    F = jh.free_energy(scene, p, jnp.concatenate([s0 - h, s0 + h]))
    fd = (np.asarray(F[len(s0) :]) - np.asarray(F[: len(s0)])) / (2 * h)
    teq = np.asarray(jh.theta_eq(scene, p, s0))
    np.testing.assert_allclose(fd, np.cos(theta) - np.cos(teq), atol=1e-9)
    sh = jh.shape_fixed_s0(scene, p, s0)
    assert np.all(np.asarray(sh.ok)) and np.all(np.asarray(sh.reason) == 0)


def _stable_pinned(eq):
    ok = np.asarray(eq.valid & eq.stable & eq.pinned)
    assert ok.sum() == 1, np.asarray(eq.s0)
    i = int(np.flatnonzero(ok)[0])
    return float(eq.s0[i]), float(eq.energy[i])


def test_issue_examples_list_the_physical_equilibrium_and_match_the_minimiser():
    """`jaxhair point --state P1 --theta 120 --w 50 --D 2` and `--state P2 --theta 100`, and the
    same at w = 20: the stable, pinned equilibrium is listed, the list is complete, and the
    discrete minimiser (free s0, N = 256 and 512, Richardson) lands on it. Measured |dE| =
    1.6e-11 (P1) and 2.8e-11 (P2) at w = 50 with N = 512, 1024, 2048 (benchmarks/ANALYTIC.md);
    with N = 256, 512 the extrapolation's own error estimate is ~4e-6, hence 1e-6 on the
    measured 2e-9. w = 200 needs N >= 1024 to resolve the boundary layer (width 1/w; at N = 512
    the minimiser stops short of its gradient target, flagged): it is in
    `benchmarks/bench_floppy.py` (|dE| = 1.4e-8 at N = 1024 with 3 levels)."""
    for state, theta, w in (
        ("P1", 120.0, 20.0),
        ("P1", 120.0, 50.0),
        ("P2", 100.0, 20.0),
        ("P2", 100.0, 50.0),
    ):
        scene = jh.Scene(state)
        p = jh.HairParams(
            theta=jnp.asarray(math.radians(theta)), w=jnp.asarray(w), D=jnp.asarray(2.0)
        )
        eq = an.equilibria(scene, p)
        assert bool(eq.complete) and int(eq.reason) == 0
        assert an.equilibria_failure_reason(eq.reason) == "complete"
        s0, energy = _stable_pinned(eq)
        assert 0.3 / w < s0 < 1.0 / w if state == "P1" else 0.05 / w < s0 < 0.3 / w, (state, w)
        y0 = stability.exact_start(scene, p, discrete.mesh(512), s0)
        r = extrapolate.solve(scene, p, 512, levels=2, y0=y0)
        assert bool(r.converged)
        assert abs(float(r.energy) - energy) < 1e-6, (float(r.energy), energy)
        assert abs(float(r.s0) - s0) < 1e-5, (float(r.s0), s0)


def test_equilibria_flags_too_many_roots():
    """With fewer slots than equilibria the list says it is incomplete, with the reason."""
    scene = jh.Scene("P1")
    p = jh.HairParams(
        theta=jnp.asarray(math.radians(120.0)), w=jnp.asarray(50.0), D=jnp.asarray(2.0)
    )
    eq = an.equilibria(scene, p, max_roots=1)
    assert not bool(eq.complete)
    assert int(eq.reason) & an.EQ_TOO_MANY_ROOTS
    assert "max_roots" in an.equilibria_failure_reason(eq.reason)


def test_profile_of_a_floppy_hair_is_the_exact_elastica():
    """psi_profile (drawing, exact starting shapes) uses the shape's log(1 - m): at w = 50 and
    200 it satisfies the elastica's first integral psi'^2/2 = w^2 [cos(alpha - psi_tip) -
    cos(alpha - psi)] and reaches psi_tip at the tip; at w = 1.5 it equals the k cd(u|k^2)
    formula of paper eq. rodform. Tolerances: central differences with h = 1e-6 leave ~1e-9
    relative in psi'^2 (measured 2e-11 at w = 1.5, 2e-16 at w = 50)."""
    sc = jh.Scene("P1")
    for w, s0 in ((1.5, 0.3), (50.0, 0.0106719788), (200.0, 0.0026304939)):
        p = jh.HairParams(theta=jnp.asarray(2.0), w=jnp.asarray(w), D=jnp.asarray(2.0))
        sh = an.shape_fixed_s0(sc, p, s0)
        s = jnp.linspace(s0 + 1e-9, 1.0, 9)

        def psi(x, p=p, s0=s0):
            return an.psi_profile(sc, p, s0, x)

        h = 1e-6
        # the nodes s and the +-h neighbours of the inner ones in ONE psi_profile call (one
        # compiled program for all three w; psi_profile is elementwise in s)
        k = s.size - 2
        vals = psi(jnp.concatenate([s[1:-1] + h, s[1:-1] - h, s]))
        psi_s = vals[2 * k :]
        d = (vals[:k] - vals[k : 2 * k]) / (2 * h)
        first = w**2 * (jnp.cos(sh.alpha - sh.psi_tip) - jnp.cos(sh.alpha - psi_s[1:-1]))
        assert float(jnp.max(jnp.abs(d**2 / 2 - first))) / w**2 < 1e-8, w
        assert abs(float(psi_s[-1] - sh.psi_tip)) < 1e-12
        if w < 2:
            sn, cn, dn, _ = jh.ellipj(w * (1 - s), sh.k**2)
            old = sh.alpha - 2 * jnp.arccos(jnp.clip(sh.k * cn / dn, -1, 1))
            assert float(jnp.max(jnp.abs(psi_s - old))) < 1e-13
