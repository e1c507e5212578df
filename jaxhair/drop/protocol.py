"""Quasi-static protocols for a drop on a row of hairs: place and relax one drop, and grow and
shrink its area to trace the hysteresis loop of both edges (host level; every solve is the one
jitted :func:`jaxhair.drop.solve` program of the row's shape, so nothing recompiles per step).

An edge that can no longer stay where it is (its margin < 0, :class:`jaxhair.drop.Margins`)
jumps by one hair: outward where it advances (the cap passes onto the outer face, or touches
down on the next tip), inward where it recedes (its tip dewets), and the drop is re-minimised
at the same area. The area where an edge lets go is found by bisection between the last step
where it held and the first where it failed (``refine`` halvings), so the advancing and
receding angles do not depend on the step size. The path of a contact sliding down an outer
face is not resolved: the jump lands on the next configuration pinned at tips.
"""

from __future__ import annotations

import math
import sys
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from jaxhair.drop.cap import cap_area
from jaxhair.drop.model import layout, pinned_contacts
from jaxhair.drop.solve import DropResult, solve
from jaxhair.params import HairParams, Scene, validate_params
from jaxhair.results import RESULTS, primary

__all__ = [
    "GAP_STATES",
    "Drop",
    "Loop",
    "check_drop_args",
    "default_span",
    "equilibrium",
    "hysteresis",
    "loop_summary",
    "states",
]

_HANDLED = RESULTS.edge_advances | RESULTS.edge_recedes | RESULTS.depinned | RESULTS.contact_at_tip
"""Findings the protocols act on (edge jumps, gap contacts released or pinned), not ends."""


def _FATAL_NAME(code):  # noqa: N802 - reads as a table lookup
    """The name of the most important finding that ends a protocol (host side)."""
    names = {v: k for k, v in vars(RESULTS).items() if not k.startswith("_")}
    return names[primary(int(code))]


GAP_STATES = ("F", "P1+", "P1-", "P2")
"""Labels of a gap under a drop (index = code): both contacts at the tips (F); pinned at the tip
of hair g, its contact on hair g + 1 slid down (P1+); the mirror (P1-); both slid down (P2,
the s0-gap of a doublet). The labels of :data:`jaxhair.dynamics.GAP_LABELS`; gaps outside the
drop have code -1 ("dry")."""


def states(i_left: int, i_right: int, gap_codes):
    """(hair labels, gap labels) of a row (host side): gaps by :data:`GAP_STATES` ("dry"
    outside the drop); hairs "dry" outside the drop, "edge" at its two edges, and inside it
    the label of the gaps on both sides where they agree, "wall" where they differ (as
    :data:`jaxhair.dynamics.HAIR_LABELS` reads a chain)."""
    codes = [int(c) for c in gap_codes]
    gaps = [GAP_STATES[c] if c >= 0 else "dry" for c in codes]
    hairs = []
    for n in range(len(codes) + 1):
        if n in (i_left, i_right):
            hairs.append("edge")
        elif i_left < n < i_right:
            hairs.append(gaps[n - 1] if codes[n - 1] == codes[n] else "wall")
        else:
            hairs.append("dry")
    return hairs, gaps


class Drop(NamedTuple):
    """A drop at equilibrium on a row: its edge hairs ``i_left``, ``i_right``, the solve
    (:class:`jaxhair.drop.DropResult`), the jumps made to get there (list of dicts),
    ``stopped``: '' or why no equilibrium was reached ('row_end': an edge reached the end of
    the row; 'too_small': the drop receded to one gap and still recedes; 'jumps': more jumps
    than the row allows; 'contacts': its gap contacts kept switching between pinned and
    sliding; in a protocol also the name of a finding of the solve that ends it, e.g. 'floods'
    (a gap wets down to the substrate: C under the drop, not modelled), 'unstable',
    'max_iter'), and ``gap_codes`` (M - 1,): every gap's state, an index into
    :data:`GAP_STATES` (-1 outside the drop)."""

    i_left: int
    i_right: int
    result: DropResult
    jumps: list
    stopped: str
    gap_codes: np.ndarray


def check_drop_args(n_hairs, area, D, steps=None, area_max=None, span=None):
    """Host-side checks (``ValueError`` naming the parameter and its range): n_hairs in [3, 512];
    area > 0 and small enough for the row (its half-disc on all n_hairs - 1 gaps, the largest
    sensible cap); steps >= 1; area_max > area; span in [1, n_hairs - 1]."""
    if not 3 <= int(n_hairs) <= 512:
        raise ValueError(f"hairs = {n_hairs} is outside the allowed range [3, 512]")
    most = 0.5 * math.pi * (0.5 * (int(n_hairs) - 1) * D) ** 2
    for name, a in (("area", area), ("area_max", area_max)):
        if a is not None and not (math.isfinite(a) and 0.0 < a <= most):
            raise ValueError(
                f"{name} = {a} is outside the allowed range (0, {most:.6g}] L^2 (a half disc on "
                f"the row's {int(n_hairs) - 1} gaps of width D = {D})"
            )
    if area_max is not None and not area_max > area:
        raise ValueError(f"area_max = {area_max} must exceed area_min = {area}")
    if steps is not None and not 1 <= int(steps) <= 100000:
        raise ValueError(f"steps = {steps} is outside the allowed range [1, 100000]")
    if span is not None and not 1 <= int(span) <= int(n_hairs) - 1:
        raise ValueError(f"span = {span} is outside the allowed range [1, {int(n_hairs) - 1}]")


def _hair_params(theta, w, D, omega, dtype):
    """Validated scalar hair parameters (ValueError naming theta, w, D or omega and its range)."""
    params = HairParams(
        jnp.asarray(theta, dtype),
        jnp.asarray(w, dtype),
        jnp.asarray(D, dtype),
        jnp.asarray(omega, dtype),
    )
    return validate_params(Scene("P1", tilted=True), params)


def default_span(area, D, n_hairs) -> int:
    """The number of gaps K whose cap on straight hairs (chord K D, flat gaps) is nearest
    90 deg for this area: K ~ (2 / D) sqrt(2 A / pi), at most n_hairs - 1."""
    best, best_err = 1, math.inf
    for k in range(1, int(n_hairs)):
        c = k * D
        phi = _phi_of_area(area, c)
        err = abs(phi - 0.5 * math.pi)
        if err < best_err:
            best, best_err = k, err
    return best


def _phi_of_area(area, c):
    lo, hi = 1e-6, math.pi - 1e-6
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if float(cap_area(c, mid)) < area:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _edge_events(m):
    """Which edges must jump: (left_advance, left_recede, right_advance, right_recede)."""
    la = bool(m.advance_left < 0) or bool(m.touch_left < 0)
    ra = bool(m.advance_right < 0) or bool(m.touch_right < 0)
    return la, bool(m.recede_left < 0), ra, bool(m.recede_right < 0)


class _Config(NamedTuple):
    """Where the drop sits and which gap contacts slide (host side): edge hairs and the
    (M - 1, 2) bool mask of free contacts (columns a, b)."""

    il: int
    ir: int
    free: np.ndarray

    def moved(self, il, ir):
        """The configuration with new edges: contacts of gaps no longer under the drop pin."""
        gaps = np.arange(self.free.shape[0])
        under = (gaps >= il) & (gaps < ir)
        return _Config(il, ir, self.free & under[:, None])

    def codes(self):
        """Gap codes (:data:`GAP_STATES`, -1 outside the drop)."""
        gaps = np.arange(self.free.shape[0])
        under = (gaps >= self.il) & (gaps < self.ir)
        code = self.free[:, 1].astype(int) + 2 * self.free[:, 0].astype(int)
        return np.where(under, code, -1)


def _solve(q, contacts, params, cfg: _Config, area):
    n_hairs = q.shape[0]
    where = layout(n_hairs, cfg.il, cfg.ir, area, q.dtype, cfg.free[:, 0], cfg.free[:, 1])
    return solve(q, params, where, contacts)


def _contact_events(r, cfg: _Config):
    """The free-contact mask after this solve's contact events, or None if none: a pinned gap
    end whose Gibbs margin fails slides (F -> P1, P1 -> P2), a sliding one that the solve
    stopped at its tip (pushed upward) pins again."""
    gibbs = np.asarray(r.margins.gaps)
    release = np.where(np.isnan(gibbs), False, gibbs < 0.0)
    climbed = cfg.free & (np.asarray(r.contacts) >= 1.0 - 1e-12)
    if not (release.any() or climbed.any()):
        return None
    return (cfg.free | release) & ~climbed


def _relax(q, contacts, params, cfg: _Config, area, jumps, step=None):
    """Jump edges and release or pin gap contacts until the drop holds (or cannot: the reason
    string). Returns (result, configuration, stopped)."""
    n_hairs = q.shape[0]
    seen = set()
    for _ in range(4 * n_hairs):
        r = _solve(q, contacts, params, cfg, area)
        la, lr, ra, rr = _edge_events(r.margins)
        if not (la or lr or ra or rr):
            free = _contact_events(r, cfg)
            if free is None:
                return r, cfg, ""
            key = (cfg.il, cfg.ir, free.tobytes())
            if key in seen:
                return r, cfg, "contacts"
            seen.add(key)
            cfg = _Config(cfg.il, cfg.ir, free)
            q, contacts = r.q, jnp.where(jnp.asarray(free), r.contacts, 1.0)
            continue
        m = r.margins
        new_il = cfg.il - 1 if la else (cfg.il + 1 if lr else cfg.il)
        new_ir = cfg.ir + 1 if ra else (cfg.ir - 1 if rr else cfg.ir)
        if new_il < 0 or new_ir > n_hairs - 1:
            return r, cfg, "row_end"
        if new_ir - new_il < 1:
            return r, cfg, "too_small"
        for side, adv, rec, theta in (
            ("left", la, lr, m.theta_left),
            ("right", ra, rr, m.theta_right),
        ):
            if adv or rec:
                jumps.append(
                    {
                        "step": step,
                        "edge": side,
                        "kind": "advance" if adv else "recede",
                        "area": float(area),
                        "theta_deg": float(theta) * 180.0 / math.pi,
                    }
                )
        cfg = cfg.moved(new_il, new_ir)
        q, contacts = r.q, jnp.where(jnp.asarray(cfg.free), r.contacts, 1.0)
    return r, cfg, "jumps"


def equilibrium(
    theta, w, D, omega=0.0, *, n_hairs=24, area, span=None, n_segments=8, dtype=None
) -> Drop:
    """One equilibrium drop of liquid area ``area`` [L^2] on a row of ``n_hairs`` hairs
    (theta, omega in rad): placed on the tips over ``span`` gaps (default
    :func:`default_span`), centred on the row, on straight hairs, relaxed by Newton, edge jumps
    and gap contacts that depin (or pin again) until both edges and every gap hold."""
    check_drop_args(n_hairs, area, D, span=span)
    k = default_span(area, D, n_hairs) if span is None else int(span)
    il = (int(n_hairs) - 1 - k) // 2
    params = _hair_params(theta, w, D, omega, dtype)
    dtype = jnp.result_type(float) if dtype is None else dtype
    q0 = jnp.zeros((int(n_hairs), int(n_segments)), dtype)
    jumps = []
    cfg = _Config(il, il + k, np.zeros((int(n_hairs) - 1, 2), bool))
    r, cfg, stopped = _relax(q0, pinned_contacts(n_hairs, dtype), params, cfg, area, jumps)
    return Drop(cfg.il, cfg.ir, r, jumps, stopped, cfg.codes())


class Loop(NamedTuple):
    """A quasi-static area protocol (numpy arrays, one entry per recorded step: the shrink branch
    from area_max, then the grow branch back to it).

    Attributes:
        area, branch: the step's area [L^2] and -1 (shrinking) / +1 (growing).
        theta_left, theta_right: apparent angles at each edge [rad].
        x_left, x_right: the edge tips' positions [L] (x of the contact line).
        i_left, i_right: the edge hairs.
        pressure, energy: P [gamma/L] and E [gamma L] per step.
        area_error: |A(q) - A| per step [L^2] (the constraint's residual).
        reason: the solve's RESULTS code per step (the codes the protocol acts on cleared: edge
            advances and recessions caused the jumps, depinned and contact_at_tip the gaps'
            changes of state).
        gap_codes: (steps, M - 1) every gap's state per step (:data:`GAP_STATES`, -1 outside
            the drop).
        jumps: list of dicts (step, edge, kind, area, theta_deg) at the refined jump areas.
        stopped: '' or why the protocol ended early (:class:`Drop`).
    """

    area: np.ndarray
    branch: np.ndarray
    theta_left: np.ndarray
    theta_right: np.ndarray
    x_left: np.ndarray
    x_right: np.ndarray
    i_left: np.ndarray
    i_right: np.ndarray
    pressure: np.ndarray
    energy: np.ndarray
    area_error: np.ndarray
    reason: np.ndarray
    gap_codes: np.ndarray
    jumps: list
    stopped: str


def _refine(q, contacts, params, cfg, a_hold, a_fail, halvings):
    """Bisect the area between a_hold (both edges hold) and a_fail (an edge fails) in the same
    configuration; returns (the area just before the jump, its result, the area just after)."""
    r_hold = _solve(q, contacts, params, cfg, a_hold)
    for _ in range(halvings):
        mid = 0.5 * (a_hold + a_fail)
        r = _solve(r_hold.q, r_hold.contacts, params, cfg, mid)
        if any(_edge_events(r.margins)):
            a_fail = mid
        else:
            a_hold, r_hold = mid, r
    return a_hold, r_hold, a_fail


def hysteresis(
    theta,
    w,
    D,
    omega=0.0,
    *,
    n_hairs=24,
    area_min,
    area_max,
    steps=200,
    span=None,
    n_segments=8,
    refine=12,
    progress=False,
    dtype=None,
) -> Loop:
    """The hysteresis loop of a drop (angles in rad, areas in L^2): placed at ``area_max`` (on
    ``span`` gaps, default :func:`default_span`), shrunk to ``area_min`` in ``steps`` steps (its
    edges recede) and grown back to ``area_max`` (they advance, if they can), as a needle in the
    drop would; each step a constrained minimum continued from the last; edges jump where they
    let go (module docstring), the jump areas refined by ``refine`` bisections; gap contacts
    under the drop slide where their Gibbs test fails and pin again where they climb back to
    the tip. ``progress`` prints a bar to stderr. Returns :class:`Loop`."""
    check_drop_args(n_hairs, area_min, D, steps=steps, area_max=area_max, span=span)
    n_hairs = int(n_hairs)
    start = equilibrium(
        theta,
        w,
        D,
        omega,
        n_hairs=n_hairs,
        area=area_max,
        span=span,
        n_segments=n_segments,
        dtype=dtype,
    )
    params = _hair_params(theta, w, D, omega, dtype)
    grow = np.linspace(area_min, area_max, int(steps) + 1)
    schedule = [(a, -1) for a in grow[::-1]] + [(a, 1) for a in grow[1:]]
    rows, codes, jumps = [], [], []
    cfg = _Config(start.i_left, start.i_right, _free_of(start.gap_codes))
    r = start.result
    stopped = start.stopped
    a_prev = float(area_max)
    bar = _Progress(len(schedule)) if progress else None
    for k, (a, branch) in enumerate(schedule):
        if stopped:
            break
        r_new = _solve(r.q, r.contacts, params, cfg, a)
        if any(_edge_events(r_new.margins)):
            a_hold, r_hold, a_fail = _refine(r.q, r.contacts, params, cfg, a_prev, a, refine)
            before = len(jumps)
            _, cfg_jump, stopped = _relax(r_hold.q, r_hold.contacts, params, cfg, a_fail, jumps, k)
            for j in jumps[before:]:  # the angles where the edge let go
                j["theta_deg"] = (
                    float(
                        r_hold.margins.theta_left
                        if j["edge"] == "left"
                        else r_hold.margins.theta_right
                    )
                    * 180.0
                    / math.pi
                )
            if stopped:
                break
            r_new, cfg, stopped = _relax(r_hold.q, r_hold.contacts, params, cfg_jump, a, jumps, k)
        elif _contact_events(r_new, cfg) is not None:
            r_new, cfg, stopped = _relax(r_new.q, r_new.contacts, params, cfg, a, jumps, k)
        r = r_new
        a_prev = float(a)
        m = r.margins
        fatal = int(r.reason) & ~_HANDLED
        if fatal and not stopped:  # not a drop the protocol can follow: record and stop
            stopped = _FATAL_NAME(fatal)
        rows.append(
            (
                a,
                branch,
                float(m.theta_left),
                float(m.theta_right),
                float(r.tip_x[cfg.il]),
                float(r.tip_x[cfg.ir]),
                cfg.il,
                cfg.ir,
                float(m.pressure),
                float(r.energy),
                abs(float(r.area) - a),
                int(r.reason) & ~_HANDLED,
            )
        )
        codes.append(cfg.codes())
        if bar:
            bar.update(k + 1)
    if bar:
        bar.close()
    # one dtype per recorded column, in the order of the row tuple above
    kinds = (float, int, float, float, float, float, int, int, float, float, float, int)
    cols = list(zip(*rows, strict=True)) if rows else [[] for _ in kinds]
    gap_codes = np.asarray(codes, int).reshape(len(codes), n_hairs - 1)
    return Loop(
        *(np.asarray(c, k) for c, k in zip(cols, kinds, strict=True)), gap_codes, jumps, stopped
    )


def _free_of(gap_codes):
    """The (M - 1, 2) free-contact mask of gap codes (:data:`GAP_STATES`)."""
    code = np.where(gap_codes < 0, 0, gap_codes)
    return np.stack([code >= 2, code % 2 == 1], axis=-1)


class _Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, total):
        self.total, self.out = total, sys.stderr

    def update(self, k):
        n = int(40 * k / self.total)
        self.out.write(f"\rhysteresis [{'#' * n}{'.' * (40 - n)}] {k}/{self.total}")
        self.out.flush()

    def close(self):
        self.out.write("\n")


def loop_summary(loop: Loop) -> dict:
    """Advancing and receding angles per edge [deg] (the median over that edge's jumps of each
    kind; None where it did not happen, then the extreme angle reached on that branch is given
    as a bound), the hysteresis per edge, and the 2D retention force per unit gamma in each
    direction: moving right (right edge advancing, left edge receding)
    f = cos(theta_R,left) - cos(theta_A,right), and moving left likewise; None where an angle
    is missing (the bound is then in ``*_bound``). ``retention_force_bounds`` brackets it where
    the advancing angle was not reached: between the value at the largest angle seen and at
    180 deg (in 2D a cap pinned on tips at one height never exceeds it)."""
    out = {}
    deg = 180.0 / math.pi
    for edge in ("left", "right"):
        theta = getattr(loop, f"theta_{edge}")
        for kind, branch, pick in (("advance", 1, np.max), ("recede", -1, np.min)):
            vals = [j["theta_deg"] for j in loop.jumps if j["edge"] == edge and j["kind"] == kind]
            key = "advancing_deg" if kind == "advance" else "receding_deg"
            out.setdefault(key, {})[edge] = float(np.median(vals)) if vals else None
            on = theta[loop.branch == branch]
            bound = float(pick(on) * deg) if on.size else None
            out.setdefault(key.replace("_deg", "_bound_deg"), {})[edge] = None if vals else bound
    out["hysteresis_deg"] = {
        e: (out["advancing_deg"][e] - out["receding_deg"][e])
        if out["advancing_deg"][e] is not None and out["receding_deg"][e] is not None
        else None
        for e in ("left", "right")
    }

    def force(rear, front):
        r, a = out["receding_deg"][rear], out["advancing_deg"][front]
        if r is None or a is None:
            return None
        return math.cos(r / deg) - math.cos(a / deg)

    out["retention_force"] = {"right": force("left", "right"), "left": force("right", "left")}

    def bounds(rear, front):
        # theta_A not reached: it lies between the largest angle seen and 180 deg
        r = out["receding_deg"][rear]
        a = out["advancing_deg"][front]
        a_lo = a if a is not None else out["advancing_bound_deg"][front]
        if r is None or a_lo is None:
            return None
        hi = 180.0 if out["advancing_deg"][front] is None else a_lo
        return [math.cos(r / deg) - math.cos(a_lo / deg), math.cos(r / deg) - math.cos(hi / deg)]

    out["retention_force_bounds"] = {
        "right": bounds("left", "right"),
        "left": bounds("right", "left"),
    }
    out["jumps"] = len(loop.jumps)
    out["stopped"] = loop.stopped
    return out
