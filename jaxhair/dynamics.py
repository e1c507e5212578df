"""How states form: overdamped dynamics of a periodic chain of hairs started from F (the question
of the paper's Fig. 5), integrated with diffrax.

Energy: :mod:`jaxhair.chain.fixed_mesh` (M hairs, N segments each, every gap with its own contact on
each of its two hairs, flooding). Units: lengths L, energies gamma L (whole chain), time tau.

Dynamics (a gradient flow, stated mobility). With E the chain energy,

    dq_{n,i}/dt = -dE/dq_{n,i}                      (hair shapes)
    da_n/dt     = -mu_c dE/da_n,  db_n/dt = -mu_c dE/db_n    (contact lines)

t is in units of tau = zeta / gamma, zeta the friction of a hair shape per unit of the metric
sum dq^2 = int (d delta psi / ds)^2 ds (mesh independent, so the flow has a limit as N grows and
its stiffness does not grow with N: the bending Hessian is I / w^2); mu_c (``contact_mobility``,
default 1) is the contact-line mobility in the same unit (velocity [L / tau] per unit of
unbalanced capillary force [gamma]). The paper gives no mobility or time scale (its Fig. 5 is a
lattice-Boltzmann run); the selected state should not depend on them if it is a property of the
energy landscape, which ``contact_mobility`` lets one test.

Bounds, pinning, flooding. A contact at the tip (c = 1) stays there while the capillary force
pushes it up (dE/dc < 0: the Gibbs test of paper eq. depin is exactly this KKT sign) and slides
down once it reverses: the velocity of a contact at c >= 1 is projected, max(0, ...) upward
motion removed, and the energy sees min(c, 1). A contact reaching the root (c = 0) means the
interface touches the substrate: the gap floods (irreversibly; both hair sides and the
substrate wet, the energy drops by |Lambda| + (b or a) cos(theta) + D cos(theta) at once, paper's
U for one gap, C once neighbours follow). Flooding is a diffrax ``Event`` (a root of
min(a_n, b_n) over the dry gaps, located by Newton on the dense output); the solve stops there,
the gap is flooded and the solve restarts (a lax.while_loop of epochs, at most M floods). A
second event stops the solve at a steady state: RMS velocity per hair below ``gtol``.

Noise: the flow is deterministic; the "machine noise" that picks the state is a seeded random
perturbation of the initial F: q_{n,i} ~ eps N(0, 1), so each hair's tip angle is perturbed by
about eps rad (rms), independent of N. Without noise F at theta = 90 deg on vertical hairs is an
(unstable) fixed point and nothing moves.

Integration: diffrax Tsit5 with a PID step-size controller (rtol, atol), vmapped over seeds and
parameters (batch axis 0 of every leaf); :func:`relax` advances a batch through a ladder of
output times with one compiled program, which gives the progress bar and the film frames.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from functools import partial
from typing import NamedTuple

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from jaxhair.chain import fixed_mesh as ce
from jaxhair.chain.fixed_mesh import ChainState
from jaxhair.params import HairParams

__all__ = [
    "DynamicsOptions",
    "Flow",
    "HAIR_LABELS",
    "GAP_LABELS",
    "RESULT_CODES",
    "advance",
    "domains",
    "gap_labels",
    "hair_labels",
    "initial_state",
    "minimum_check",
    "relax",
    "simulate",
    "start",
    "summary",
    "time_ladder",
    "velocity",
]

GAP_LABELS = ("F", "P1+", "P1-", "P2", "U")
"""Gap labels (index = code): both contacts at the tips (F, or the tip-tip gap of a doublet/U);
pinned at the tip of hair n, low on hair n + 1 (P1+); the mirror (P1-); both contacts low (the
s0-gap of a doublet P2); flooded (U: wetted down to the substrate)."""

HAIR_LABELS = ("F", "P1+", "P1-", "P2", "U", "C", "wall")
"""Hair labels from its (left, right) gaps: F (F, F); P1+ (P1+, P1+); P1- (P1-, P1-); P2 (a tip
gap and a low gap); U (a tip gap and a flooded one); C (both flooded); wall (anything else: the
hair between two different domains)."""

RESULT_CODES = ("converged", "t_max reached", "max_steps reached", "too many floods")
"""Meaning of :attr:`Flow.code`: 0 stopped by the steady-state event, 1 ran to the last output
time, 2 diffrax hit ``max_steps`` in one epoch, 3 more flood epochs than allowed."""


@dataclasses.dataclass(frozen=True)
class DynamicsOptions:
    """Static solver settings (hashable; a jit static argument).

    Attributes:
        rtol, atol: PID step-size controller tolerances of the Tsit5 solve.
        gtol: steady state when the RMS velocity per hair |dX/dt| / sqrt(M) < gtol [1/tau].
            Keep it well above rtol: once the steps of the explicit solver sit at their
            stability limit (about 1.6 tau here) the accepted local error, ~ rtol |X|, leaves a
            velocity floor of that order (measured: rtol 1e-6 left 1-2e-7 after 1e4 tau).
        max_steps: diffrax steps per epoch (between floods).
        max_epochs: epochs per :func:`advance` call (each flood starts one).
        tip_tol: a contact with c >= 1 - tip_tol counts as at the tip (labels, Hessian).
    """

    rtol: float = 1e-7
    atol: float = 1e-9
    gtol: float = 1e-6
    max_steps: int = 20000
    max_epochs: int = 256
    tip_tol: float = 1e-6


class Flow(NamedTuple):
    """State of one (or, with leading axes, a batch of) flows.

    Attributes:
        state: :class:`jaxhair.chain.fixed_mesh.ChainState`.
        flooded: (M,) bool, flooded gaps.
        t: time reached [tau].
        done: stopped at a steady state.
        code: :data:`RESULT_CODES` index of the last :func:`advance`.
        steps: accepted + rejected diffrax steps so far.
        floods: number of flood events so far.
    """

    state: ChainState
    flooded: jax.Array
    t: jax.Array
    done: jax.Array
    code: jax.Array
    steps: jax.Array
    floods: jax.Array


def initial_state(key, n_hairs: int, n_segments: int, noise) -> ChainState:
    """F with noise: straight hairs at Omega (q = 0), contacts at the tips, plus q ~ noise N(0, 1)
    (an rms tip-angle perturbation of about ``noise`` rad per hair)."""
    st = ce.straight_state(n_hairs, n_segments)
    return st._replace(q=noise * jax.random.normal(key, st.q.shape, st.q.dtype))


def velocity(state: ChainState, flooded, params: HairParams, contact_mobility=1.0) -> ChainState:
    """dX/dt of the projected gradient flow (module docstring): contacts at the tip that are
    pushed up do not move, flooded gaps' contacts are frozen."""
    g = jax.grad(lambda s: ce.energy(s, flooded, params))(state)

    def contact(c, gc):
        v = -contact_mobility * gc
        v = jnp.where((c >= 1.0) & (v > 0.0), 0.0, v)  # pinned while the Gibbs test holds
        return jnp.where(flooded, 0.0, v)

    return ChainState(-g.q, contact(state.a, g.a), contact(state.b, g.b))


def _rms(v: ChainState):
    m = v.a.shape[-1]
    tot = jnp.sum(v.q**2) + jnp.sum(v.a**2) + jnp.sum(v.b**2)
    return jnp.sqrt(tot / m)


def _flood_margin(state: ChainState, flooded):
    return jnp.min(jnp.where(flooded, 2.0, jnp.minimum(state.a, state.b)))


def _advance_one(flow: Flow, params: HairParams, mu_c, t1, opts: DynamicsOptions) -> Flow:
    term = diffrax.ODETerm(lambda t, y, fl: velocity(y, fl, params, mu_c))
    solver = diffrax.Tsit5()
    ctrl = diffrax.PIDController(rtol=opts.rtol, atol=opts.atol)
    event = diffrax.Event(
        cond_fn=[
            lambda t, y, args, **kw: _flood_margin(y, args),
            lambda t, y, args, **kw: _rms(velocity(y, args, params, mu_c)) < opts.gtol,
        ],
        root_finder=optx.Newton(rtol=1e-10, atol=1e-12),
        direction=[False, None],
    )

    def epoch(carry):
        fl, k = carry
        sol = diffrax.diffeqsolve(
            term,
            solver,
            t0=fl.t,
            t1=t1,
            dt0=None,
            y0=fl.state,
            args=fl.flooded,
            stepsize_controller=ctrl,
            event=event,
            max_steps=opts.max_steps,
            throw=False,
        )
        y = jax.tree_util.tree_map(lambda v: v[-1], sol.ys)
        t = sol.ts[-1]
        flood_ev, steady = sol.event_mask
        # the gap whose contact reached the root, and any other within 1e-9 of it
        m = jnp.where(fl.flooded, jnp.inf, jnp.minimum(y.a, y.b))
        new = flood_ev & ((m <= 1e-9) | (jnp.arange(m.shape[0]) == jnp.argmin(m)))
        flooded = fl.flooded | new
        y = y._replace(a=jnp.where(flooded, 0.0, y.a), b=jnp.where(flooded, 0.0, y.b))
        maxed = sol.result == diffrax.RESULTS.max_steps_reached
        code = jnp.where(steady, 0, jnp.where(maxed, 2, 1)).astype(jnp.int32)
        nfl = fl.floods + jnp.sum(new).astype(jnp.int32)
        steps = fl.steps + jnp.asarray(sol.stats["num_steps"]).astype(jnp.int32)
        return Flow(y, flooded, t, steady, code, steps, nfl), k + 1

    def cond(carry):
        fl, k = carry
        more = (fl.t < t1) & (fl.code != 2) & ~fl.done
        return more & (k < opts.max_epochs)

    start = flow._replace(code=jnp.ones_like(flow.code))
    out, k = jax.lax.while_loop(cond, epoch, (start, jnp.int32(0)))
    code = jnp.where(out.done, 0, jnp.where((k >= opts.max_epochs) & (out.t < t1), 3, out.code))
    code = code.astype(jnp.int32)
    return out._replace(code=code)


@partial(jax.jit, static_argnames=("opts",))
def advance(flow: Flow, params: HairParams, contact_mobility, t1, opts: DynamicsOptions) -> Flow:
    """Advance a batch of flows (leading axis B on every leaf of ``flow``, ``params`` and
    ``contact_mobility``) to time ``t1`` [tau] or to their steady state; finished members
    (``done``) do not move. One compiled program per (B, M, N, opts)."""
    return jax.vmap(lambda f, p, mu: _advance_one(f, p, mu, t1, opts))(
        flow, params, contact_mobility
    )


def start(states: ChainState) -> Flow:
    """A batch of flows at t = 0 from initial states (leading batch axis), no gap flooded."""
    bsz, m = states.a.shape
    zi = jnp.zeros((bsz,), jnp.int32)
    return Flow(
        states, jnp.zeros((bsz, m), bool), jnp.zeros((bsz,)), jnp.zeros((bsz,), bool), zi, zi, zi
    )


def time_ladder(t_max: float = 2.0e4, t_first: float = 1.0, per_decade: int = 4):
    """Output times t_first .. t_max, ``per_decade`` per decade (geometric): the frames of a run."""
    n = max(1, int(round(per_decade * math.log10(t_max / t_first))))
    return np.geomspace(t_first, t_max, n + 1)


def _bar(i, n, msg, stream):
    width = 30
    fill = int(round(width * i / n))
    stream.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {i}/{n} {msg}")
    if i == n:
        stream.write("\n")
    stream.flush()


# The chain dynamics has no Laplace pressure: these fields are broadcast to the batch.
_PARAM_FIELDS = ("theta", "w", "D", "omega", "a_over_dy")


def _batched(params: HairParams, bsz: int) -> HairParams:
    if params.pressure is not None:  # pytree structure, so known outside jit
        raise ValueError("params.pressure must be None: the chain dynamics has no Laplace pressure")
    return HairParams(
        *(jnp.broadcast_to(jnp.asarray(getattr(params, f), float), (bsz,)) for f in _PARAM_FIELDS)
    )


def relax(
    flow: Flow,
    params: HairParams,
    contact_mobility=1.0,
    *,
    times=None,
    opts: DynamicsOptions = DynamicsOptions(),
    frames: bool = False,
    progress: bool = False,
):
    """Run a batch of flows through the output ``times`` (default :func:`time_ladder`), stopping
    early once every member is at a steady state. Host loop around the compiled :func:`advance`.
    ``params`` leaves and ``contact_mobility`` are broadcast to the batch. Returns the final
    :class:`Flow` and, with ``frames=True``, the list of (t, Flow) after each output time."""
    bsz = flow.t.shape[0]
    params = _batched(params, bsz)
    mu = jnp.broadcast_to(jnp.asarray(contact_mobility, float), (bsz,))
    times = time_ladder() if times is None else np.asarray(times)
    out = [] if frames else None
    for i, t1 in enumerate(times):
        flow = advance(flow, params, mu, jnp.asarray(float(t1)), opts)
        if frames:
            out.append((float(t1), flow))
        n_done = int(np.sum(np.asarray(flow.done)))
        if progress:
            _bar(i + 1, len(times), f"t = {t1:.3g} tau, {n_done}/{bsz} steady", sys.stderr)
        if n_done == bsz:
            if progress and i + 1 < len(times):
                _bar(len(times), len(times), "all steady", sys.stderr)
            break
    return (flow, out) if frames else flow


# ---------------------------------------------------------------- labels and domains


def gap_labels(state: ChainState, flooded, tip_tol: float = 1e-6):
    """Integer gap codes (index into :data:`GAP_LABELS`), shape (M,)."""
    ta = state.a >= 1.0 - tip_tol
    tb = state.b >= 1.0 - tip_tol
    code = jnp.where(ta & tb, 0, jnp.where(ta, 1, jnp.where(tb, 2, 3)))
    return jnp.where(flooded, 4, code)


def hair_labels(gaps):
    """Integer hair codes (index into :data:`HAIR_LABELS`) from gap codes (M,): hair n sits
    between gap n - 1 (left) and gap n (right)."""
    left, right = jnp.roll(gaps, 1), gaps
    lo, hi = jnp.minimum(left, right), jnp.maximum(left, right)
    code = jnp.full(gaps.shape, 6)
    code = jnp.where((left == 0) & (right == 0), 0, code)
    code = jnp.where((left == 1) & (right == 1), 1, code)
    code = jnp.where((left == 2) & (right == 2), 2, code)
    code = jnp.where((lo == 0) & (hi == 3), 3, code)
    code = jnp.where((lo == 0) & (hi == 4), 4, code)
    code = jnp.where((left == 4) & (right == 4), 5, code)
    return code


def domains(labels) -> int:
    """Number of maximal runs of equal labels around the ring (1 for a uniform chain)."""
    lab = np.asarray(labels)
    changes = int(np.sum(lab != np.roll(lab, 1)))
    return max(1, changes)


# ---------------------------------------------------------------- minimum test


def _free_mask(state: ChainState, flooded, tip_tol):
    """Free variables of a final state, flattened like
    :func:`jaxhair.chain.fixed_mesh.flat_state`: all curvatures; contacts of dry gaps strictly
    below the tip (a contact at the tip is a strongly active bound where pinned, with da = 0 in
    the critical cone)."""
    fa = ~flooded & (state.a < 1.0 - tip_tol)
    fb = ~flooded & (state.b < 1.0 - tip_tol)
    return jnp.concatenate([jnp.ones(state.q.size, bool), fa, fb])


def minimum_check(state: ChainState, flooded, params: HairParams, tip_tol: float = 1e-6):
    """(projected gradient RMS per hair, smallest Hessian eigenvalue on the free variables, Gibbs
    margin) of one final state: a minimum has the first ~0, the second > 0, the third >= 0 (the
    smallest upward force -dE/dc on the contacts at the tips) [gamma, per unit of variable]."""
    m, n = state.q.shape
    free = _free_mask(state, flooded, tip_tol)
    fun = lambda v: ce.energy(ce.unflatten(v, m, n), flooded, params)  # noqa: E731
    v = ce.flat_state(state)
    g = jax.grad(fun)(v)
    hess = jax.hessian(fun)(v)
    big = 1e6
    hf = jnp.where(free[:, None] & free[None, :], hess, 0.0) + jnp.diag(jnp.where(free, 0.0, big))
    lam = jnp.linalg.eigvalsh(hf)[0]
    gr = jnp.sqrt(jnp.sum(jnp.where(free, g, 0.0) ** 2) / m)
    at_tip = ~free & jnp.concatenate([jnp.zeros(state.q.size, bool), ~flooded, ~flooded])
    margin = jnp.min(jnp.where(at_tip, -g, jnp.inf))
    return gr, lam, margin


@partial(jax.jit, static_argnames=("tip_tol",))
def _batched_check(states, flooded, params, tip_tol):
    return jax.vmap(lambda s, f, p: minimum_check(s, f, p, tip_tol))(states, flooded, params)


# ---------------------------------------------------------------- host summary


def summary(flow: Flow, params: HairParams, seeds, opts: DynamicsOptions = DynamicsOptions()):
    """JSON-ready dict {"runs": [...], "summary": {...}} for a finished batch (host side); the
    minimum test (:func:`minimum_check`) decides ``converged`` together with the steady-state
    event."""
    bsz, m = flow.flooded.shape
    pb = _batched(params, bsz)
    gcode = jax.vmap(lambda s, f: gap_labels(s, f, opts.tip_tol))(flow.state, flow.flooded)
    hcode = jax.vmap(hair_labels)(gcode)
    energies = jax.vmap(ce.energy)(flow.state, flow.flooded, pb)
    gr, lam, margin = _batched_check(flow.state, flow.flooded, pb, opts.tip_tol)
    runs = []
    for i in range(bsz):
        hl = [HAIR_LABELS[c] for c in np.asarray(hcode[i])]
        gl = [GAP_LABELS[c] for c in np.asarray(gcode[i])]
        n_p1 = sum(h in ("P1+", "P1-") for h in hl)
        uniform = all(h == "P1+" for h in hl) or all(h == "P1-" for h in hl)
        ok = bool(flow.done[i]) and float(gr[i]) < 10 * opts.gtol and float(lam[i]) > 0.0
        ok = ok and float(margin[i]) >= 0.0
        runs.append(
            {
                "seed": int(seeds[i]),
                "hair_states": hl,
                "gap_states": gl,
                "fraction_P1": n_p1 / m,
                "fraction_U": sum(h == "U" for h in hl) / m,
                "fraction_C": sum(h == "C" for h in hl) / m,
                "uniform_P1": bool(uniform),
                "domains": domains(hcode[i]),
                "energy": float(energies[i]),
                "energy_per_hair": float(energies[i]) / m,
                "converged": bool(ok),
                "result": RESULT_CODES[int(flow.code[i])],
                "grad_rms": float(gr[i]),
                "hessian_min": float(lam[i]),
                "gibbs_margin": float(margin[i]) if math.isfinite(float(margin[i])) else None,
                "time": float(flow.t[i]),
                "steps": int(flow.steps[i]),
                "floods": int(flow.floods[i]),
            }
        )
    summ = {
        "fraction_uniform_P1": float(np.mean([r["uniform_P1"] for r in runs])),
        "mean_fraction_P1": float(np.mean([r["fraction_P1"] for r in runs])),
        "mean_fraction_U": float(np.mean([r["fraction_U"] for r in runs])),
        "mean_fraction_C": float(np.mean([r["fraction_C"] for r in runs])),
        "fraction_converged": float(np.mean([r["converged"] for r in runs])),
    }
    return {"runs": runs, "summary": summ}


# ---------------------------------------------------------------- one-call driver


def simulate(
    params: HairParams,
    *,
    n_hairs: int,
    seeds,
    n_segments: int = 12,
    noise: float = 1e-3,
    base_seed: int = 0,
    contact_mobility=1.0,
    times=None,
    opts: DynamicsOptions = DynamicsOptions(),
    frames: bool = False,
    progress: bool = False,
):
    """Flows from F with noise for every seed in ``seeds`` (one batch), at scalar (or
    batch-shaped) ``params``: the initial perturbation of seed s uses the key
    fold_in(PRNGKey(base_seed), s). Returns what :func:`relax` returns."""
    seeds = [int(s) for s in seeds]
    root = jax.random.PRNGKey(int(base_seed))
    keys = jnp.stack([jax.random.fold_in(root, s) for s in seeds])
    states = jax.vmap(lambda k: initial_state(k, n_hairs, n_segments, noise))(keys)
    return relax(
        start(states),
        params,
        contact_mobility,
        times=times,
        opts=opts,
        frames=frames,
        progress=progress,
    )
