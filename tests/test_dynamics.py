"""Chain energy with per-gap contacts and flooding (jaxhair.chain_energy) and the gradient flow
from F (jaxhair.dynamics, the paper's Fig. 5 question).

Cheap by construction: every flow here is one batch of B = 2 chains of M = 8 hairs with N = 8
segments, so all flows share one compiled program per DynamicsOptions (two: the default and the
tight-tolerance rerun)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize as so
from helpers import p1_tilted_equilibria

from jaxhair import analytic, discrete
from jaxhair import chain_energy as ce
from jaxhair import dynamics as dy
from jaxhair.params import HairParams, Scene

M, N = 8, 8
DEG = math.pi / 180.0
# the paper's Fig. 5 point, vertical (run 0) and tilted by 5 deg (run 1), as one batch
FIG5 = HairParams(
    theta=jnp.array([90.0, 90.0]) * DEG,
    w=jnp.array([0.98, 0.98]),
    D=jnp.array([2.0, 2.0]),
    omega=jnp.array([0.0, 5.0]) * DEG,
    a_over_dy=jnp.zeros(2),
)


def _one(params: HairParams, i):
    return HairParams(
        *[
            jnp.asarray(v)[i]
            for v in (params.theta, params.w, params.D, params.omega, params.a_over_dy)
        ]
    )


def _singlet_equilibria(params: HairParams):
    """analytic.equilibria of the tilted singlet at each point of a batch (its 2D scene: a/Dy
    does not enter), through tests/helpers.py's p1_tilted_equilibria: one compiled program,
    the one tests/test_analytic.py compiles (the persistent cache serves the second file)."""
    rows = np.stack([np.asarray(v) for v in (params.theta, params.w, params.D, params.omega)], 1)
    return p1_tilted_equilibria(rows)


def _member(tree, i):
    return jax.tree_util.tree_map(lambda v: v[i], tree)


def _flat_energy(v, flooded, params):
    return ce.energy(ce.unflatten(v, M, N), flooded, params)


def _random_state(seed, scale=0.3):
    rng = np.random.default_rng(seed)
    return ce.ChainState(
        jnp.asarray(scale * rng.normal(size=(M, N))),
        jnp.asarray(rng.uniform(0.1, 1.0, M)),
        jnp.asarray(rng.uniform(0.1, 1.0, M)),
    )


# ---------------------------------------------------------------- the energy


@pytest.mark.parametrize("k", [1, 3, 5])
def test_uniform_p1_is_m_times_the_single_hair_energy(k):
    """A uniform P1+ chain with its contact on node k equals M x jaxhair.discrete.energy with
    rule "exact" and s0 = k/N (the same piecewise-linear hair; only rounding differs)."""
    p = HairParams(theta=1.3, w=1.4, D=2.0, omega=0.07)
    q = np.random.default_rng(k).normal(size=N) * 0.3
    st = ce.ChainState(jnp.tile(q, (M, 1)), jnp.ones(M), jnp.full(M, k / N))
    e_chain = ce.energy(st, jnp.zeros(M, bool), p)
    # discrete's scaled curvatures use sqrt(h1) = sin(zeta)/sqrt(k) = sqrt(1/N): the same q
    y = jnp.concatenate([jnp.array([math.asin(math.sqrt(k / N))]), jnp.asarray(q)])
    e_one = discrete.energy(Scene("P1", tilted=True), p, discrete.Mesh(k, N - k, "exact"), y)
    assert abs(float(e_chain) - M * float(e_one)) < 1e-12 * M


def test_f_is_zero_and_c_is_the_collapsed_energy():
    p = HairParams(theta=1.3, w=1.4, D=2.0, omega=0.0)
    assert float(ce.energy(ce.straight_state(M, N), jnp.zeros(M, bool), p)) == 0.0
    st = ce.ChainState(jnp.zeros((M, N)), jnp.zeros(M), jnp.zeros(M))
    e_c = float(ce.energy(st, jnp.ones(M, bool), p)) / M
    assert abs(e_c - (-2.0 - math.cos(1.3) * 4.0)) < 1e-14  # PHYSICS.md: -D - cos(theta)(D + 2)


@pytest.mark.parametrize("seed", [0, 1])
def test_mirror_symmetry(seed):
    """x -> -x maps hair n to hair -n, gap n to gap -n-1 (a and b swap roles), q -> -q and
    Omega -> -Omega: the energy is unchanged. This checks the b-side geometry independently of
    the a-side."""
    st = _random_state(seed)
    flooded = jnp.asarray(np.random.default_rng(seed + 7).uniform(size=M) < 0.3)
    hair = (-np.arange(M)) % M
    gap = (-np.arange(M) - 1) % M
    mir = ce.ChainState(-st.q[hair], jnp.zeros(M).at[gap].set(st.b), jnp.zeros(M).at[gap].set(st.a))
    fl_m = jnp.zeros(M, bool).at[gap].set(flooded)
    p = HairParams(theta=1.4, w=1.2, D=2.0, omega=0.1)
    pm = HairParams(theta=1.4, w=1.2, D=2.0, omega=-0.1)
    e, em = ce.energy(st, flooded, p), ce.energy(mir, fl_m, pm)
    assert abs(float(e) - float(em)) < 1e-12


def test_contact_gradient_is_continuous_across_nodes():
    """d E / d b is continuous when b crosses a node (exact in-segment integration): the
    one-sided derivatives 1e-7 either side of node 3/N agree to O(1e-7)."""
    p = HairParams(theta=1.4, w=1.2, D=2.0, omega=0.0)
    st = _random_state(3)
    fl = jnp.zeros(M, bool)
    g = jax.grad(lambda b: ce.energy(st._replace(b=b), fl, p))
    node = 3.0 / N
    lo = g(st.b.at[2].set(node - 1e-7))[2]
    hi = g(st.b.at[2].set(node + 1e-7))[2]
    assert abs(float(lo - hi)) < 1e-5


# ---------------------------------------------------------------- pinning by the Gibbs test


def test_tilted_f_depins_only_the_left_contacts():
    """F on hairs tilted toward +x at theta = 90 deg: the right contact a_n sees the interface
    at 90 - Omega < theta from the hair (pinned, does not move), the left contact b_n at
    90 + Omega > theta (slides down): PHYSICS.md, Gibbs at a tip; this is what makes P1+."""
    v = dy.velocity(ce.straight_state(M, N), jnp.zeros(M, bool), _one(FIG5, 1))
    assert np.all(np.asarray(v.a) == 0.0)
    assert np.all(np.asarray(v.b) < -1e-3)


@pytest.mark.parametrize("theta_deg, moves", [(100.0, False), (80.0, True)])
def test_vertical_f_pinned_iff_hydrophobic(theta_deg, moves):
    """Vertical F: every contact stays pinned for theta > 90 deg and depins for theta < 90."""
    p = HairParams(theta=theta_deg * DEG, w=0.98, D=2.0, omega=0.0)
    v = dy.velocity(ce.straight_state(M, N), jnp.zeros(M, bool), p)
    speeds = np.abs(np.concatenate([np.asarray(v.a), np.asarray(v.b)]))
    assert np.all(speeds > 1e-3) if moves else np.all(speeds == 0.0)


# ---------------------------------------------------------------- labels


def test_labels_and_domains():
    # gaps: F F | P1+ P1+ | F U F U  -> hairs from (left, right) gap pairs
    gaps = jnp.array([0, 0, 1, 1, 0, 4, 0, 4])
    hairs = [dy.HAIR_LABELS[c] for c in np.asarray(dy.hair_labels(gaps))]
    # hair n sits between gap n-1 and gap n; gap -1 is gap 7 (U)
    assert hairs == ["U", "F", "wall", "P1+", "wall", "U", "U", "U"]
    assert dy.domains(dy.hair_labels(gaps)) == 5
    assert dy.domains(jnp.zeros(M, int)) == 1
    st = ce.ChainState(
        jnp.zeros((4, N)), jnp.array([1.0, 1.0, 0.3, 0.0]), jnp.array([1.0, 0.4, 1.0, 0.0])
    )
    codes = dy.gap_labels(st, jnp.array([False, False, False, True]))
    assert [dy.GAP_LABELS[c] for c in np.asarray(codes)] == ["F", "P1+", "P1-", "U"]


# ---------------------------------------------------------------- the flow


TIMES = dy.time_ladder(t_max=2.0e4, per_decade=8)


@pytest.fixture(scope="module")
def fig5_flow():
    keys = jax.random.split(jax.random.PRNGKey(1), 2)
    st = jax.vmap(lambda k: dy.initial_state(k, M, N, 1e-3))(keys)
    start = dy.start(st)
    final, frames = dy.relax(start, FIG5, times=TIMES, frames=True)
    return start, final, frames


def _energy(flow, i):
    return float(ce.energy(_member(flow.state, i), flow.flooded[i], _one(FIG5, i)))


def test_energy_never_increases(fig5_flow):
    """Deterministic flow (the noise is in the start only): E(t) is non-increasing at every
    output time, floods included (their jumps are negative). Tolerance 1e-12: rounding."""
    start, _, frames = fig5_flow
    for i in range(2):
        e = [_energy(start, i)] + [_energy(f, i) for _, f in frames]
        assert np.all(np.diff(e) <= 1e-12), (i, np.diff(e).max())


def test_final_states_are_minima(fig5_flow):
    """Both runs stop at the steady-state event, with projected gradient ~ gtol, a positive
    definite Hessian on the free variables and every tip contact held by a positive Gibbs
    force."""
    _, final, _ = fig5_flow
    out = dy.summary(final, FIG5, [0, 1])
    for r in out["runs"]:
        assert r["result"] == "converged" and r["converged"], r
        assert r["hessian_min"] > 1e-3 and r["gibbs_margin"] > 0


def test_fig5_outcomes(fig5_flow):
    """The model at the paper's Fig. 5 point (M = 8, N = 8, noise 1e-3): tilted hairs end in
    uniform P1+ with the contact at the analytic singlet's s0 = 0.38104 (analytic.equilibria)
    to the discretisation error (measured 5e-4 at N = 8, O(h^2) and below 2e-3); vertical hairs
    end with flooded gaps (U regions) for this seed."""
    _, final, _ = fig5_flow
    out = dy.summary(final, FIG5, [0, 1])
    assert out["runs"][1]["uniform_P1"]
    assert set(out["runs"][1]["hair_states"]) == {"P1+"}
    eq = _singlet_equilibria(FIG5)[1]
    s0 = float(np.asarray(eq.s0)[np.asarray(eq.stable)][0])
    assert np.max(np.abs(np.asarray(final.state.b[1]) - s0)) < 2e-3
    assert int(final.floods[0]) > 0 and not out["runs"][0]["uniform_P1"]


def test_fixed_points_are_bounded_lbfgs_minima(fig5_flow):
    """scipy L-BFGS-B with the bounds 0 <= a, b <= 1 on the same chain energy (flooded gaps
    fixed), started 1e-3 away from each final flow state, returns to it: max deviation below
    2e-4 (measured 3e-5; L-BFGS-B stops on relative reduction of E) and the same energy to
    1e-10."""
    _, final, _ = fig5_flow
    rng = np.random.default_rng(0)
    # one compiled value-and-gradient for both runs (flooded gaps and parameters as arguments)
    value_and_grad = jax.jit(jax.value_and_grad(_flat_energy))
    for i in range(2):
        st, fl, p = _member(final.state, i), final.flooded[i], _one(FIG5, i)

        def fun(v, fl=fl, p=p):
            return value_and_grad(jnp.asarray(v), fl, p)

        v0 = np.asarray(ce.flat_state(st))
        cbounds = [(0.0, 0.0) if f else (0.0, 1.0) for f in np.asarray(fl)] * 2
        bounds = [(None, None)] * (M * N) + cbounds
        lo = np.array([-np.inf if b[0] is None else b[0] for b in bounds])
        hi = np.array([np.inf if b[1] is None else b[1] for b in bounds])
        vp = np.clip(v0 + 1e-3 * rng.normal(size=v0.size), lo, hi)
        res = so.minimize(
            lambda v: tuple(np.asarray(x, float) for x in fun(v)),  # noqa: B023
            vp,
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"ftol": 1e-15, "gtol": 1e-11, "maxiter": 5000},
        )
        assert np.max(np.abs(res.x - v0)) < 2e-4
        assert abs(res.fun - float(fun(v0)[0])) < 1e-10


def test_results_do_not_depend_on_the_tolerance(fig5_flow):
    """rtol 1e-7 -> 1e-9 (atol 1e-9 -> 1e-11): same labels, same floods, final variables within
    1e-4 (set by where the steady-state event stops, gtol = 1e-6: |dX| ~ gtol / lambda_min)."""
    start, final, _ = fig5_flow
    tight = dy.relax(start, FIG5, times=TIMES, opts=dy.DynamicsOptions(rtol=1e-9, atol=1e-11))
    a, b = dy.summary(final, FIG5, [0, 1]), dy.summary(tight, FIG5, [0, 1])
    for ra, rb in zip(a["runs"], b["runs"], strict=True):
        assert ra["gap_states"] == rb["gap_states"]
    for x, y in zip(final.state, tight.state, strict=True):
        assert float(jnp.max(jnp.abs(x - y))) < 1e-4


@jax.jit
def _exact_profiles(params, s0):
    """analytic.psi_profile of the tilted singlet at contact ``s0`` on the N + 1 mesh nodes, for
    every point of the batch: one compiled call (eagerly, the elliptic profile is dispatched op
    by op, seconds per point)."""
    s = jnp.linspace(0.0, 1.0, N + 1)
    return jax.vmap(lambda p, s0_: analytic.psi_profile(Scene("P1", tilted=True), p, s0_, s))(
        params, s0
    )


def test_uniform_p1_stays():
    """Start at the exact singlet (analytic.psi_profile at its stable s0, sampled on the mesh)
    inside P1's stable region, vertical (theta = 90, w = 1.5) and tilted (the Fig. 5 point):
    the chain stays uniform P1+ and b moves only by the discretisation error (< 5e-3)."""
    p = HairParams(
        theta=jnp.array([90.0, 90.0]) * DEG,
        w=jnp.array([1.5, 0.98]),
        D=jnp.array([2.0, 2.0]),
        omega=jnp.array([0.0, 5.0]) * DEG,
        a_over_dy=jnp.zeros(2),
    )
    s0s = []
    for eq in _singlet_equilibria(p):  # the compiled equilibria of test_fig5_outcomes
        s0s.append(float(np.asarray(eq.s0)[np.asarray(eq.stable)][0]))
    psi = _exact_profiles(p, jnp.asarray(s0s))  # (2, N + 1)
    states = []
    for i in range(2):
        q = jnp.diff(psi[i]) / math.sqrt(1.0 / N)
        states.append(ce.ChainState(jnp.tile(q, (M, 1)), jnp.ones(M), jnp.full(M, s0s[i])))
    batch = jax.tree_util.tree_map(lambda *v: jnp.stack(v), *states)
    final = dy.relax(dy.start(batch), p, times=TIMES)
    out = dy.summary(final, p, [0, 1])
    for i in range(2):
        assert set(out["runs"][i]["hair_states"]) == {"P1+"} and out["runs"][i]["converged"]
        assert np.max(np.abs(np.asarray(final.state.b[i]) - s0s[i])) < 5e-3


# ---------------------------------------------------------------- the command


def test_cli_dynamics_json(capsys, tmp_path):
    import json

    from jaxhair.cli import main

    argv = [
        "dynamics",
        "--theta",
        "90",
        "--w",
        "0.98",
        "--omega",
        "5",
        "--hairs",
        str(M),
        "--seeds",
        "2",
        "--n",
        str(N),
        "--json",
        "--quiet",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    keys = {
        "seed",
        "hair_states",
        "gap_states",
        "fraction_P1",
        "fraction_U",
        "uniform_P1",
        "energy",
        "converged",
        "time",
    }
    assert len(out["runs"]) == 2 and all(keys <= set(r) for r in out["runs"])
    assert out["summary"]["fraction_uniform_P1"] == 1.0
    assert {"fraction_uniform_P1", "mean_fraction_P1", "mean_fraction_U"} <= set(out["summary"])
    assert (tmp_path / "dynamics_final.png").exists() and (tmp_path / "film").is_dir()


@pytest.mark.parametrize(
    "flag, value, name",
    [
        ("--hairs", "1", "--hairs"),
        ("--seeds", "0", "--seeds"),
        ("--noise", "0.9", "--noise"),
        ("--theta", "190", "--theta"),
        ("--n", "1000", "--n"),
    ],
)
def test_cli_dynamics_bad_input(capsys, flag, value, name):
    from jaxhair.cli import main

    base = {"--theta": "90", "--w": "0.98"}
    base[flag] = value
    argv = ["dynamics"] + [x for kv in base.items() for x in kv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and "allowed range" in err[0]


def test_hessian_of_nearly_straight_hairs_is_accurate():
    """F at theta = 100 deg with hairs straight to 1e-7 rad: all contacts pinned, so the
    free Hessian is the shape block, close to I / w^2 (straight hairs, flat interface). Autodiff
    of sin(x)/x gave -4.6 here under jit (second derivative off by eps/x^2); the Maclaurin sinc
    keeps the jitted, vmapped test equal to the eager one (to 1e-9) and positive."""
    p = HairParams(theta=100.0 * DEG, w=0.98, D=2.0, omega=1.0 * DEG)
    st = ce.straight_state(M, N)
    st = st._replace(q=1e-7 * jnp.asarray(np.random.default_rng(5).normal(size=(M, N))))
    fl = jnp.zeros(M, bool)
    eager = dy.minimum_check(st, fl, p)
    # a batch of two copies: the shapes of the B = 2 flows, whose compiled check (dy.summary in
    # the tests above) serves this call
    batch = jax.tree_util.tree_map(lambda v: jnp.stack([v, v]), st)
    pb = HairParams(*[jnp.full(2, v, float) for v in (p.theta, p.w, p.D, p.omega, 0.0)])
    jitted = dy._batched_check(batch, jnp.stack([fl, fl]), pb, 1e-6)
    assert float(eager[1]) > 0.5
    assert np.all(np.abs(np.asarray(jitted[1]) - float(eager[1])) < 1e-9)
    # and sinc itself against sin(x)/x where the latter is accurate
    x = jnp.linspace(0.1, math.pi / 2, 7)
    assert float(jnp.max(jnp.abs(ce.sinc(x) - jnp.sin(x) / x))) < 1e-15
