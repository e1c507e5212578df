"""The chain of independently bending hairs (jaxhair.chain): its reductions to the single-hair
energies, an independent evaluation of a non-uniform chain, the Bloch decomposition against
dense chain Hessians, the k = 0 block against the analytic single-hair stability, and the
instability band of P1 near the critical point (D/L = 2).

Compilation dominates the cost, so every physical check shares a few batched calls on one
N = 16 mesh (module fixtures)."""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import analytic
from jaxhair import chain as ch
from jaxhair import discrete as dd
from jaxhair import stability as stb
from jaxhair.params import HairParams, Scene

# Compilation dominates: the P1 and P2 batches (fixtures p1, p2) are computed once and most tests
# assert on them; the others reuse their compiled shapes where they can.

DEG = math.pi / 180.0
D = 2.0
K9 = ch.wavenumbers(9)
SPEC1 = ch.p1_spec(8, 8)
SPEC2 = ch.p2_spec(8, 8)

# P1 points (w, s0), parametrised by the contact point (theta follows): the k = 0 checks on both
# sides of the analytic fold, a point deep in P1, one just below the fold for w > w* (no band
# there), and one inside the band at w = 0.8 (N = 16 band: s0 in (0.8870, 0.8914)).
P1_POINTS = [
    (1.0, 0.50),
    (1.0, 0.70),
    (1.0, 0.80),
    (1.0, 0.90),
    (1.5, 0.45),
    (1.5, 0.75),
    (1.0, 0.74),
    (0.8, 0.889),
]
IN_BAND = 7
DEEP = 4
P2_POINTS = [(1.5, 0.30), (1.5, 0.70), (2.0, 0.20), (2.0, 0.75)]


def _params(w, theta=0.5 * math.pi, omega=0.0):
    w = jnp.asarray(w, float)
    return HairParams(
        jnp.broadcast_to(jnp.asarray(theta, float), w.shape), w, D + 0.0 * w, omega + 0.0 * w
    )


def _pick(tree, i):
    return jax.tree_util.tree_map(lambda a: a[i], tree)


@pytest.fixture(scope="module")
def p1():
    w, s0 = (np.asarray(v) for v in zip(*P1_POINTS, strict=True))
    pol, st = ch.stability_at_contact(SPEC1, _params(w), jnp.asarray(s0), K9)
    return w, s0, pol, st


@pytest.fixture(scope="module")
def p2():
    w, s0 = (np.asarray(v) for v in zip(*P2_POINTS, strict=True))
    pol, st = ch.stability_at_contact(SPEC2, _params(w), jnp.asarray(s0), K9)
    return w, s0, pol, st


H_FD = 1e-4


@pytest.fixture(scope="module")
def exact():
    """Exact shapes at the P1 and P2 points and at s0 -/+ H_FD (one call per state)."""
    out = {}
    for state, pts in (("P1", P1_POINTS), ("P2", P2_POINTS)):
        w, s0 = (np.asarray(v) for v in zip(*pts, strict=True))
        s = np.concatenate([s0, s0 - H_FD, s0 + H_FD])
        sh = analytic.shape_fixed_s0(
            Scene(state), _params(jnp.asarray(np.tile(w, 3))), jnp.asarray(s)
        )
        teq = np.asarray(math.pi - sh.alpha + sh.psi0).reshape(3, -1)
        beta = np.asarray(sh.alpha - sh.psi_tip).reshape(3, -1)[0]
        out[state] = (teq[0], (teq[2] - teq[1]) / (2 * H_FD), beta)
    return out


def _random_cell(spec, rng, s0=0.6, scale=0.3):
    """A cell with its free contacts at s0 (and s0 + 0.2 for a second one) and random shapes."""
    x = np.asarray(rng.normal(size=spec.n_vars)) * scale
    for lay in spec.layouts:
        for i in range(len(lay.free)):
            x[lay.offset + i] = s0 + 0.2 * i
    return jnp.asarray(x)


# ---------------------------------------------------------------- energy and reductions


@partial(jax.jit, static_argnums=0)
def _cell_and_single_energy(three_d, x, p):
    """(chain energy of the one-hair cell, jaxhair.discrete's P1 energy of the same hair on the
    8 + 8 midpoint mesh): one compiled call per scene (eagerly, both dispatch op by op)."""
    mesh = dd.Mesh(8, 8, "midpoint")
    spec = ch.p1_spec(8, 8, three_d=three_d)
    scene = Scene("P1", tilted=True, three_d=three_d)
    g = ch.geometry(x, spec, p)[0]
    y = dd.encode(scene, p, mesh, g.psi, x[0])
    return ch.energy(x, spec, p), dd.energy(scene, p, mesh, y)


@pytest.mark.parametrize("omega", [0.0, 5 * DEG, -5 * DEG])
def test_one_hair_cell_is_the_single_hair_energy(omega):
    """M = 1 (a = tip, b = s0): exactly jaxhair.discrete's P1 energy, midpoint rule, same mesh,
    for any shape (not only equilibria), tilted roots and the 3D mapping included."""
    rng = np.random.default_rng(1)
    for three_d in (False, True):
        spec = ch.p1_spec(8, 8, three_d=three_d)
        p = HairParams(
            jnp.asarray(100 * DEG),
            jnp.asarray(1.3),
            jnp.asarray(D),
            jnp.asarray(omega),
            jnp.asarray(0.1),
        )
        x = _random_cell(spec, rng, 0.55)
        e_chain, e_single = _cell_and_single_energy(three_d, x, p)
        assert abs(float(e_chain) - float(e_single)) < 1e-13


def test_doublet_cell_is_twice_the_single_hair_doublet():
    """M = 2 with gap 0 (tip, tip) and gap 1 (s0, s0), mirror-image hairs: twice the single-hair
    P2 energy, |Lambda| - D = -(x(1) - x(s0)) per hair."""
    rng = np.random.default_rng(2)
    mesh = dd.Mesh(8, 8, "midpoint")
    scene = Scene("P2")
    p = _params(jnp.asarray(1.7), 105 * DEG)
    x0 = _random_cell(SPEC1, rng, 0.4, 0.2)
    x = jnp.concatenate([x0, x0.at[1:].multiply(-1.0)])
    g = ch.geometry(x, SPEC2, p)
    np.testing.assert_allclose(g[1].psi, -g[0].psi, atol=1e-15)
    y = dd.encode(scene, p, mesh, g[0].psi, x0[0])
    assert abs(float(ch.energy(x, SPEC2, p)) - 2 * float(dd.energy(scene, p, mesh, y))) < 1e-13


def _reference_chain_energy(cells, spec, theta, w, d):
    """Independent numpy evaluation of the chain energy (module docstring formula), hair by
    hair with explicit loops: piecewise-linear psi, midpoint positions."""
    hairs = []
    for cell in cells:
        for lay in spec.layouts:
            v = np.asarray(cell[lay.offset : lay.offset + lay.size])
            c = list(v[: len(lay.free)])
            q = v[len(lay.free) :]
            bounds = [0.0, *c, 1.0]
            h = np.concatenate(
                [[(bounds[j + 1] - bounds[j]) / n] * n for j, n in enumerate(lay.pieces)]
            )
            psi = np.concatenate([[0.0], np.cumsum(q * np.sqrt(h))])
            xs, zs = [0.0], [0.0]
            for i in range(len(h)):
                m = 0.5 * (psi[i] + psi[i + 1])
                xs.append(xs[-1] + h[i] * math.sin(m))
                zs.append(zs[-1] + h[i] * math.cos(m))
            nodes = np.concatenate([[0.0], np.cumsum(h)])

            def where(side, kind, c=c, lay=lay, xs=xs, zs=zs, nodes=nodes):
                if kind == "tip":
                    return 1.0, (xs[-1], zs[-1])
                if kind == "flooded":
                    return 0.0, None
                s = c[lay.free.index(side)]
                i = int(np.argmin(abs(nodes - s)))
                return s, (xs[i], zs[i])

            hairs.append(
                (0.5 * float(q @ q) / w**2, where("left", lay.left), where("right", lay.right))
            )
    m = len(hairs)
    gaps = spec.gaps * len(cells)
    e = 0.0
    for n in range(m):
        bend, (cl, _), (cr, ra) = hairs[n]
        e += bend - math.cos(theta) * ((1 - cl) + (1 - cr))
        if gaps[n].flooded:
            e += -d * (1 + math.cos(theta))
        else:
            _, rb = hairs[(n + 1) % m][1]
            e += math.hypot(rb[0] + d - ra[0], rb[1] - ra[1]) - d
    return e


@pytest.mark.parametrize("name", ["P1x3", "P2x2", "Q1x2", "Ux2"])
def test_nonuniform_chain_against_reference(name):
    """Chains of 3-4 hairs with different random shapes and contacts in every hair (the coupling
    of neighbouring hairs through each gap), against the independent reference."""
    spec, copies = {
        "P1x3": (SPEC1, 3),
        "P2x2": (SPEC2, 2),
        "Q1x2": (ch.q1_spec(4, 5, 3), 2),
        "Ux2": (ch.u_spec(8), 2),
    }[name]
    rng = np.random.default_rng(3)
    cells = jnp.stack([_random_cell(spec, rng, 0.3 + 0.1 * c) for c in range(copies)])
    theta, w = 95 * DEG, 1.4
    e = float(ch.energy(cells, spec, _params(jnp.asarray(w), theta)))
    assert abs(e - _reference_chain_energy(np.asarray(cells), spec, theta, w, D)) < 1e-12


def test_flat_states():
    """Straight hairs: F (tips everywhere) has E = 0; U (one flooded gap per pair) has
    E = -D (1 + cos theta) - 2 cos theta per pair; P1 at s0 has -(1 - s0) cos(theta) + the
    interface excess sqrt(D^2 + (1 - s0)^2) - D."""
    theta = 80 * DEG
    p = _params(jnp.asarray(1.0), theta)
    f_spec = ch.ChainSpec((ch.Gap("tip", "tip"),), ((8,),))
    assert float(ch.energy(jnp.zeros(8), f_spec, p)) == 0.0
    u = float(ch.energy(jnp.zeros(16), ch.u_spec(8), p))
    assert abs(u - (-D * (1 + math.cos(theta)) - 2 * math.cos(theta))) < 1e-14
    x = jnp.zeros(17).at[0].set(0.3)
    e = float(ch.energy(x, SPEC1, p))
    assert abs(e - (-0.7 * math.cos(theta) + math.hypot(D, 0.7) - D)) < 1e-14


def test_spec_validation():
    with pytest.raises(ValueError, match="mesh pieces"):
        ch.ChainSpec((ch.Gap("tip", "free"),), ((16,),))
    with pytest.raises(ValueError, match="'tip' or 'free'"):
        ch.Gap("top", "free")
    assert SPEC2.contact_indices.tolist() == [0, 17]
    assert len(SPEC2.shape_indices) == 32


# ---------------------------------------------------------------- equilibria and Bloch blocks


def test_equilibria_converge_and_match_analytic(p1, p2, exact):
    """The polished states are critical points of the full periodic energy, their angle is the
    exact theta_eq(s0) = pi - alpha + psi0 to O(h^2) (N = 16: 1e-3 rad), the doublet's two
    contacts agree on it, and the Gibbs margins match theta - beta with the exact
    beta = alpha - psi_tip (pi/2 - psi_tip for P2)."""
    for (_, _, pol, st), state in ((p1, "P1"), (p2, "P2")):
        teq, _, beta = exact[state]
        np.testing.assert_allclose(np.asarray(pol.theta), teq, atol=2e-3)
        assert np.all(np.asarray(st.grad_norm) < 1e-10)
        assert np.all(np.asarray(pol.theta_spread) < 1e-12)
        np.testing.assert_allclose(np.asarray(st.pin_margin), teq - beta, atol=2e-3)


def test_k0_block_is_the_single_hair_stability(p1, p2, exact):
    """The k = 0 block's lowest eigenvalue has the sign of d theta_eq/d s0 (paper eq.
    stabilityYoung), from central differences of the exact theta_eq, for P1 and P2."""
    for (_, _, _, st), state in ((p1, "P1"), (p2, "P2")):
        slope = exact[state][1]
        assert np.all(np.abs(slope) > 2e-3)  # the sign is resolved at N = 16 at these points
        np.testing.assert_array_equal(np.asarray(st.lam_k0) > 0, slope > 0)


def test_p1_band_inside_and_outside(p1):
    """Inside the band (w = 0.8, s0 = 0.889): stable with periodicity enforced, unstable at
    k = pi (neighbouring hairs in antiphase). Deep in P1 (w = 1.5, theta ~ 104.5 deg): every
    wavenumber stable. Just below the fold at w = 1.0 (> w* ~ 0.88): no band, the weakest mode
    is k = 0 itself."""
    _, _, pol, st = p1
    inside = _pick(st, IN_BAND)
    assert float(inside.lam_k0) > 1e-3 and float(inside.pin_margin) > 0
    assert float(inside.lam_min) < -1e-3 and float(inside.k_min) == pytest.approx(math.pi)
    assert bool(inside.periodic_stable) and not bool(inside.stable)
    assert 90.43 < math.degrees(float(pol.theta[IN_BAND])) < 90.44
    assert "unstable at k = 3.1416" in ch.verdict(inside)
    deep = _pick(st, DEEP)
    assert bool(deep.stable) and float(np.min(deep.lam_k)) > 0.1
    assert ch.verdict(deep).startswith("stable")
    near = _pick(st, 6)
    assert bool(near.stable) and float(near.k_min) == 0.0


def test_k0_spectrum_equals_single_hair_free_hessian(p1):
    """The k = 0 block of the one-hair cell is the single-hair Hessian of
    :func:`jaxhair.stability.free_hessian` in (s0, q) on the same mesh (8 + 8 segments,
    midpoint rule; the two energies are identical, see the first test): the chain Hessian
    comes from cell variables (s0, q) directly, the single-hair one from (zeta, q) through the
    change of variables, so agreement to rounding (1e-9 relative to eigenvalues of order 1)
    checks that change. In band and deep in P1."""
    w, _, pol, st = p1
    mesh = dd.Mesh(8, 8, "midpoint")
    scene = Scene("P1")
    spectrum = jax.jit(lambda x, p: ch.bloch_spectrum(x, SPEC1, p, jnp.zeros(1))[0])
    hess = jax.jit(lambda y, p: stb.free_hessian(scene, p, mesh, y).eigenvalues)
    for i in (IN_BAND, DEEP):
        p = _params(jnp.asarray(w[i]), pol.theta[i])
        x = pol.x[i]
        y = x.at[0].set(jnp.arcsin(jnp.sqrt(x[0])))
        lam_single = np.asarray(hess(y, p))
        lam_chain = np.asarray(spectrum(x, p))
        np.testing.assert_allclose(lam_single, lam_chain, rtol=1e-9, atol=1e-9)
        assert abs(lam_single[0] - float(st.lam_k0[i])) < 1e-9


def test_doublet_against_all_wavenumbers(p2):
    """P2: the stable doublets (before the fold) are stable at every k, the weakest mode being
    k = 0; beyond the fold the k = 0 block is unstable. Tips joined: pinned."""
    _, _, _, st = p2
    np.testing.assert_array_equal(np.asarray(st.stable), [True, False, True, False])
    np.testing.assert_array_equal(np.asarray(st.k_min), 0.0)
    assert np.all(np.asarray(st.pin_margin) > 0)


def test_bloch_blocks_equal_dense_chain(p1, p2):
    """A chain of K cells has exactly the union of the Bloch spectra at k = 2 pi j / K: P1 with
    K = 4 hairs at the in-band point, P2 with K = 2 cells (4 hairs)."""
    hessian = jax.jit(ch.chain_hessian, static_argnums=1)
    spectrum = jax.jit(ch.bloch_spectrum, static_argnums=1)
    edge = jax.jit(ch.edge_spectra, static_argnums=1)
    for (w, _, pol, _), spec, i, copies in ((p1, SPEC1, IN_BAND, 4), (p2, SPEC2, 0, 2)):
        p = _params(jnp.asarray(w[i]), pol.theta[i])
        x = pol.x[i]
        dense = np.linalg.eigvalsh(np.asarray(hessian(ch.replicate(x, copies), spec, p)))
        k = jnp.concatenate([ch.chain_wavenumbers(copies), jnp.asarray([0.0, math.pi])])
        lam = spectrum(x, spec, p, k)
        np.testing.assert_allclose(dense, np.sort(np.ravel(lam[:copies])), atol=1e-10)
        # the real edge path agrees with the complex one at k = 0 and pi
        np.testing.assert_allclose(edge(x, spec, p), lam[copies:], atol=1e-11)


def test_fixed_theta_newton_reproduces_contact_path(p1):
    """Newton at fixed theta (the state the user asks for by its angle), started from the exact
    shape, lands on the state of the contact parametrisation, with the same verdict."""
    w, s0, pol, st = p1
    idx = [DEEP, 0]
    p = _params(jnp.asarray(w[idx]), pol.theta[np.asarray(idx)])
    pol2, st2 = ch.stability_at_theta(SPEC1, p, jnp.asarray(s0[idx]), K9)
    np.testing.assert_allclose(pol2.x, pol.x[np.asarray(idx)], atol=1e-10)
    np.testing.assert_allclose(st2.lam_k, st.lam_k[np.asarray(idx)], atol=1e-10)


def test_loop_vmap_jit_agree(p1):
    """Energy and the lowest Bloch eigenvalues of the in-band and deep states: a Python loop
    of jitted calls, vmap(jit) and jit(vmap) agree."""
    w, _, pol, _ = p1
    idx = np.asarray([IN_BAND, DEEP])
    xs, ws, ths = pol.x[idx], jnp.asarray(w[idx]), pol.theta[idx]

    def fun(x, w_, th):
        p = HairParams(th, w_, jnp.asarray(D), jnp.asarray(0.0))
        return ch.energy(x, SPEC1, p), ch.bloch_spectrum(x, SPEC1, p, K9[::4])[:, 0]

    jitted = jax.jit(fun)
    loop = [jitted(xs[i], ws[i], ths[i]) for i in range(2)]
    loop = jax.tree_util.tree_map(lambda *a: np.stack(a), *loop)
    # vmap of the jitted function (batching rules) and jit of the vmapped one; a plain eager
    # vmap of a Hessian dispatches op by op and costs far more than it tests
    for out in (jax.vmap(jitted)(xs, ws, ths), jax.jit(jax.vmap(fun))(xs, ws, ths)):
        for a, b in zip(
            jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(loop), strict=True
        ):
            np.testing.assert_allclose(np.asarray(a), b, rtol=1e-12, atol=1e-14)


# ---------------------------------------------------------------- convergence, long chains


def test_band_converges_in_n():
    """The band at w = 0.8: its edges in s0 (k = 0 and k = pi crossings) for N = 16 and 32 agree
    to 5e-4 and its width in theta to 5%; at w = 0.9 (> w*) there is no band."""
    out = {}
    for n in (16, 32):
        spec = ch.p1_spec(n // 2, n // 2)
        s = jnp.linspace(0.88, 0.895, 61)
        th, lam0, lampi, _, _ = ch.edges_at_contact(spec, _params(jnp.full(s.shape, 0.8)), s)
        th, lam0, lampi = (np.asarray(v) for v in (th, lam0, lampi))

        def cross(v, s=s, th=th):
            i = int(np.argmax(v < 0))
            t = v[i - 1] / (v[i - 1] - v[i])
            return float(s[i - 1] + t * (s[i] - s[i - 1])), th[i - 1] + t * (th[i] - th[i - 1])

        (s_f, th_f), (s_pi, th_pi) = cross(lam0), cross(lampi)
        out[n] = (s_f, s_pi, math.degrees(th_f - th_pi))
        assert s_pi < s_f and th_pi < th_f
    assert abs(out[16][0] - out[32][0]) < 5e-4 and abs(out[16][1] - out[32][1]) < 5e-4
    assert abs(out[16][2] / out[32][2] - 1) < 0.05
    spec = ch.p1_spec(8, 8)
    s = jnp.linspace(0.78, 0.84, 61)  # the batch size above: the N = 16 program is reused
    _, lam0, lampi, _, _ = ch.edges_at_contact(spec, _params(jnp.full(s.shape, 0.9)), s)
    first = lambda v: int(np.argmax(np.asarray(v) < 0))  # noqa: E731
    assert first(lampi) >= first(lam0)


def test_long_chains_see_the_band(p1):
    """Dense chains of M = 2, 3 and 16 hairs at the in-band point: every even chain contains
    k = pi and is unstable; the dense lowest eigenvalue equals the Bloch minimum for each M."""
    w, _, pol, _ = p1  # the in-band state (w = 0.8, s0 = 0.889) of the shared P1 batch
    x = pol.x[IN_BAND]
    p = _params(jnp.asarray(w[IN_BAND]), pol.theta[IN_BAND])
    hessian = jax.jit(ch.chain_hessian, static_argnums=1)
    # one compiled spectrum for every M: the M chain wavenumbers padded to 16 with k = 0
    # (already among them), which leaves the minimum unchanged
    spectrum = jax.jit(lambda k: jnp.min(ch.bloch_spectrum(x, SPEC1, p, k)))
    for m in (2, 3, 16):
        dense = np.linalg.eigvalsh(np.asarray(hessian(ch.replicate(x, m), SPEC1, p)))[0]
        k = jnp.zeros(16).at[:m].set(ch.chain_wavenumbers(m))
        bloch = float(spectrum(k))
        assert abs(dense - bloch) < 1e-10
        if m % 2 == 0:
            assert dense < 0


def test_periodic_stability_from_theta():
    """The user-facing driver: from (theta, w) via analytic.equilibria to the verdict."""
    # the leaf shapes of test_fixed_theta_newton_reproduces_contact_path: its compiled
    # stability_at_theta serves the driver's second step
    p = _params(jnp.asarray([1.5, 1.5]), jnp.asarray([100 * DEG, 70 * DEG]))
    s0, pol, st = ch.periodic_stability("P1", p, n_lower=8, n_upper=8, k=K9)
    assert np.all(np.isfinite(s0)) and np.all(np.asarray(st.stable))
    np.testing.assert_allclose(pol.theta, p.theta)
