"""Independent numpy/scipy reference: fine discretisation of one periodic hair (no JAX).

Model (see ``PHYSICS.md``; lengths in units of L, energies in units of gamma*L per hair).
An inextensible rod with arc length ``s`` in [0, 1], tangent ``(sin psi, cos psi)``, root at
the origin clamped at ``psi(0) = Omega``.  The energy relative to the fully suspended state is

    E = 1/(2 w^2) int_0^1 psi'(s)^2 ds - (1 - s0) cos(theta) + |Lambda| - D

with ``Lambda = D e_x - (r(1) - r(s0))`` for the singlet "P1" and
``|Lambda| = D - (x(1) - x(s0))`` for the doublet "P2" (so ``|Lambda| - D = -(x(1) - x(s0))``
there, independent of D while the hairs do not touch).

Discretisation (second order, energy error O(h^2)):

* Moving mesh that keeps s0 a node: ``n1 = n/2`` uniform segments of length ``h1 = s0/n1`` on
  [0, s0] and ``n2 = n/2`` uniform segments of length ``h2 = (1 - s0)/n2`` on [s0, 1].  The
  split does not depend on s0, so the discrete energy is a smooth function of s0.
* Unknowns: node angles ``psi_0 .. psi_n`` (``psi_0 = Omega`` fixed), parametrised by scaled
  curvatures ``q_i = (psi_{i+1} - psi_i)/sqrt(h_i)``.  In these variables the bending energy is
  exactly ``sum_i q_i^2 / (2 w^2)`` (Hessian ``I/w^2``), which keeps the Newton system
  well conditioned for every n and degenerates gracefully when s0 -> 0 or s0 -> 1.
* Bending: centred difference ``sum_i (psi_{i+1} - psi_i)^2 / (2 w^2 h_i)`` (the exact energy
  of the piecewise-linear interpolant of psi).
* Positions: trapezoid rule on the nodal tangents,
  ``r_{i+1} = r_i + h_i (t(psi_i) + t(psi_{i+1}))/2``.  Only ``r(1) - r(s0)`` (the upper
  nodes) enters the energy.

Because the lower nodes enter only through the bending term, the discrete minimiser is exactly
linear in psi on [0, s0] (the exact solution is too), and the discrete Euler-Lagrange equations
give ``D cos(alpha) = -(psi0 - Omega)/(w^2 s0)`` for P1 exactly, i.e. to solver precision.

Minimisation: ``scipy.optimize.minimize(method="trust-exact")`` with the analytic gradient and
dense analytic Hessian (the interface term has a rank-one plus diagonal Hessian in the node
angles, mapped to ``q`` by the cumulative-sum Jacobian), stopped at gradient norm (in ``q``)
below ``1e-12`` and polished by plain Newton steps (trust-exact stops early once the energy
decrease reaches rounding); a result is accepted when the gradient norm is below ``1e-10`` and the
Hessian is positive definite.  Several starting shapes are tried in turn if one fails.

The minimisation over s0 uses the envelope derivative ``dE/ds0`` at fixed node angles (exact
for the discrete problem at its minimum), a downhill bracket search from ``s0_init`` and
``scipy.optimize.brentq`` on ``dE/ds0``; boundary minima at s0 = 0 or 1 are returned as such.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

__all__ = [
    "STATES",
    "minimise_fixed_s0",
    "minimise_free_s0",
    "energy_derivative_s0",
    "richardson",
    "observed_order",
]

STATES = ("P1", "P2")
GTOL = 1e-12  # gradient-norm target of the Newton solver (in q variables)
ACCEPT_GTOL = 1e-10  # accept a solve only below this gradient norm


class _Problem:
    """Discrete energy, gradient and Hessian in scaled-curvature variables q (length n)."""

    def __init__(self, state, s0, w, D, theta, omega, n):
        if state not in STATES:
            raise ValueError(f"state must be one of {STATES}, got {state!r}")
        if n < 2 or n % 2:
            raise ValueError("n must be an even integer >= 2")
        if not 0.0 <= s0 <= 1.0:
            raise ValueError("s0 must lie in [0, 1]")
        if w <= 0:
            raise ValueError("w must be positive")
        self.state, self.s0, self.w, self.D = state, float(s0), float(w), float(D)
        self.theta, self.omega, self.n = float(theta), float(omega), int(n)
        self.n1 = self.n2 = n // 2
        self.h1 = self.s0 / self.n1
        self.h2 = (1.0 - self.s0) / self.n2
        self.h = np.concatenate([np.full(self.n1, self.h1), np.full(self.n2, self.h2)])
        self.sqh = np.sqrt(self.h)
        self.s = np.concatenate([[0.0], np.cumsum(self.h)])
        self.s[self.n1] = self.s0
        self.s[-1] = 1.0
        # trapezoid weights of the upper nodes n1..n (in units of h2)
        wts = np.ones(self.n2 + 1)
        wts[0] = wts[-1] = 0.5
        self.wts = wts
        self.c = self.h2 * wts

    # --- maps between q and node angles ----------------------------------------------------
    def psi(self, q):
        return self.omega + np.concatenate([[0.0], np.cumsum(self.sqh * q)])

    def q_from_psi(self, psi):
        dpsi = np.diff(psi)
        q = np.zeros(self.n)
        pos = self.h > 0
        q[pos] = dpsi[pos] / self.sqh[pos]
        return q

    # --- interface term as a function of the upper node angles -----------------------------
    def _iface(self, psi_up):
        """Return (f, g, p, d, lam, alpha): f = |Lambda| - D, gradient g, Hessian pp^T + diag(d)."""
        c = self.c
        sx, cz = np.sin(psi_up), np.cos(psi_up)
        dx, dz = c @ sx, c @ cz
        if self.state == "P1":
            lx, lz = self.D - dx, -dz
            lam = math.hypot(lx, lz)
            alpha = math.atan2(lx, lz)
            g = -c * np.sin(alpha - psi_up)
            p = -c * np.cos(alpha - psi_up) / math.sqrt(lam)
            d = c * np.cos(alpha - psi_up)
            return lam - self.D, g, p, d, lam, alpha
        # P2: |Lambda| - D = -(x(1) - x(s0))
        g = -c * cz
        d = c * sx
        return -dx, g, None, d, self.D - dx, 0.5 * math.pi

    def energy(self, q):
        psi = self.psi(q)
        f = self._iface(psi[self.n1 :])[0]
        return 0.5 * (q @ q) / self.w**2 - (1.0 - self.s0) * math.cos(self.theta) + f

    def grad(self, q):
        psi = self.psi(q)
        g_psi = np.zeros(self.n)  # derivative w.r.t. psi_1 .. psi_n
        g_psi[self.n1 - 1 :] = self._iface(psi[self.n1 :])[1]
        return q / self.w**2 + self.sqh * np.cumsum(g_psi[::-1])[::-1]

    def hess(self, q):
        psi = self.psi(q)
        _, _, p, d, _, _ = self._iface(psi[self.n1 :])
        n, n1 = self.n, self.n1
        d_full = np.zeros(n)
        d_full[n1 - 1 :] = d
        rc = np.cumsum(d_full[::-1])[::-1]  # (A^T diag(d) A)_ik = sqh_i sqh_k rc[max(i, k)]
        idx = np.arange(n)
        H = np.outer(self.sqh, self.sqh) * rc[np.maximum.outer(idx, idx)]
        if p is not None:
            p_full = np.zeros(n)
            p_full[n1 - 1 :] = p
            ap = self.sqh * np.cumsum(p_full[::-1])[::-1]
            H += np.outer(ap, ap)
        H[np.diag_indices(n)] += 1.0 / self.w**2
        return H


def _starts(prob, psi_init):
    """Starting node-angle profiles, tried in order."""
    s = prob.s
    out = []
    if psi_init is not None:
        out.append(np.asarray(psi_init, dtype=float))
    out.append(np.full(prob.n + 1, prob.omega))  # straight
    out.append(prob.omega + 0.3 * s * (2.0 - s))  # small positive bend
    out.append(prob.omega + 1.0 * s * (2.0 - s))  # larger positive bend
    out.append(prob.omega - 0.3 * s * (2.0 - s))  # small negative bend
    return out


def _newton_polish(prob, q, steps=4):
    """A few plain Newton steps: trust-exact stops once the energy decrease hits rounding."""
    gn = float(np.linalg.norm(prob.grad(q)))
    for _ in range(steps):
        if gn < 1e-15:
            break
        try:
            q_new = q - np.linalg.solve(prob.hess(q), prob.grad(q))
        except np.linalg.LinAlgError:
            break
        gn_new = float(np.linalg.norm(prob.grad(q_new)))
        if not gn_new < gn:
            break
        q, gn = q_new, gn_new
    return q, gn


def _solve(prob, psi_init=None):
    best = None
    for psi_start in _starts(prob, psi_init):
        q0 = prob.q_from_psi(psi_start)
        res = optimize.minimize(
            prob.energy,
            q0,
            jac=prob.grad,
            hess=prob.hess,
            method="trust-exact",
            options={"gtol": GTOL, "maxiter": 2000},
        )
        res.x, gn = _newton_polish(prob, res.x)
        min_eig = float(np.linalg.eigvalsh(prob.hess(res.x))[0])
        ok = gn < ACCEPT_GTOL and min_eig > 0.0
        cand = (ok, res, gn, min_eig)
        if ok:
            return cand
        if best is None or gn < best[2]:
            best = cand
    return best


def _pack(prob, res, gn, min_eig, ok):
    q = res.x
    psi = prob.psi(q)
    t = np.stack([np.sin(psi), np.cos(psi)])
    r = np.concatenate([np.zeros((2, 1)), np.cumsum(0.5 * prob.h * (t[:, 1:] + t[:, :-1]), 1)], 1)
    f, g_up, _, _, lam, alpha = prob._iface(psi[prob.n1 :])
    bending = 0.5 * float(q @ q) / prob.w**2
    return {
        "energy": float(prob.energy(q)),
        "alpha": float(alpha),
        "psi0": float(psi[prob.n1]),
        "psi_tip": float(psi[-1]),
        "psi": psi,
        "s": prob.s.copy(),
        "x": r[0],
        "z": r[1],
        "grad_norm": gn,
        "success": bool(ok),
        "min_hess_eig": min_eig,
        "bending": bending,
        "lambda_len": float(lam),
        "s0": prob.s0,
        "n1": prob.n1,
        "n2": prob.n2,
        # lower-segment curvature implied by the discrete Euler-Lagrange equations
        "kappa_lower": float(-(prob.w**2) * np.sum(g_up)),
        "touching": bool(prob.state == "P2" and 2.0 * r[0][-1] >= prob.D),
        "nit": int(res.nit),
    }


def minimise_fixed_s0(state, s0, w, D, theta, omega=0.0, n=256, psi_init=None):
    """Minimise the discrete energy of one hair over its shape at fixed s0.

    Parameters
    ----------
    state : "P1" (singlet) or "P2" (doublet).
    s0 : contact height on the neighbouring hair, in [0, 1].
    w : elastocapillary number sqrt(gamma/K) L.
    D : hair spacing in units of L.
    theta : Young contact angle (radians); it only shifts the energy by -(1 - s0) cos(theta).
    omega : root inclination Omega (radians, positive toward +x).
    n : total number of segments (even); n/2 on [0, s0] and n/2 on [s0, 1].
    psi_init : optional starting node angles (length n + 1), tried first.

    Returns
    -------
    dict with ``energy`` (per hair, units gamma L, relative to F), ``alpha`` (direction of the
    interface force on the tip from +z: atan2(Lambda_x, Lambda_z) for P1, pi/2 for P2),
    ``psi0`` = psi(s0), ``psi_tip`` = psi(1), node arrays ``psi``, ``s``, ``x``, ``z``,
    ``grad_norm`` (Euclidean norm of the gradient in the scaled curvature variables),
    ``success`` (gradient norm < 1e-10 and positive definite Hessian) and diagnostics
    (``min_hess_eig``, ``bending``, ``lambda_len``, ``kappa_lower``, ``touching``, ``nit``).
    """
    prob = _Problem(state, s0, w, D, theta, omega, n)
    ok, res, gn, min_eig = _solve(prob, psi_init)
    return _pack(prob, res, gn, min_eig, ok)


def energy_derivative_s0(state, sol, w, D, theta, omega=0.0):
    """dE/ds0 of the discrete minimum ``sol`` (a result of :func:`minimise_fixed_s0`).

    Envelope theorem at fixed node angles: with kappa_i = (psi_{i+1} - psi_i)/h_i,
    dE/ds0 = -mean_lower(kappa^2)/(2w^2) + mean_upper(kappa^2)/(2w^2) + cos(theta)
    - (1/n2) d(|Lambda| - D)/dh2.  The lower curvature is taken from the Euler-Lagrange
    relation (exactly uniform), so s0 = 0 is handled; s0 = 1 uses the analytic limit
    cos(theta) + sin(Omega).
    """
    s0 = sol["s0"]
    if s0 >= 1.0:
        return math.cos(theta) + math.sin(omega)
    n1, n2 = sol["n1"], sol["n2"]
    psi = sol["psi"]
    h2 = (1.0 - s0) / n2
    kap_up = np.diff(psi[n1:]) / h2
    kl = sol["kappa_lower"]
    wts = np.ones(n2 + 1)
    wts[0] = wts[-1] = 0.5
    up = psi[n1:]
    sx, sz = wts @ np.sin(up), wts @ np.cos(up)
    if state == "P1":
        a = sol["alpha"]
        dlam_dh2 = -(math.sin(a) * sx + math.cos(a) * sz)
    else:
        dlam_dh2 = -sx
    return (
        -0.5 * kl**2 / w**2
        + 0.5 * float(np.mean(kap_up**2)) / w**2
        + math.cos(theta)
        - dlam_dh2 / n2
    )


def minimise_free_s0(state, w, D, theta, omega=0.0, n=256, s0_init=0.5, xtol=1e-13):
    """Minimise over the shape and over s0 in [0, 1]: the local minimum downhill of s0_init.

    Walks downhill in s0 from ``s0_init`` (steps 0.02, doubling) until dE/ds0 changes sign or
    a boundary is reached, then solves dE/ds0 = 0 with ``brentq`` (``xtol``).  Returns the
    dict of :func:`minimise_fixed_s0` at the optimum plus ``s0`` and ``dE_ds0``.
    Inner solves are warm-started from the previous shape.
    """
    cache = {}
    last = {"psi": None}

    def solve(s):
        s = min(max(float(s), 0.0), 1.0)
        if s not in cache:
            sol = minimise_fixed_s0(state, s, w, D, theta, omega, n, psi_init=last["psi"])
            last["psi"] = sol["psi"]
            sol["dE_ds0"] = energy_derivative_s0(state, sol, w, D, theta, omega)
            cache[s] = sol
        return cache[s]

    def g(s):
        return solve(s)["dE_ds0"]

    s = min(max(float(s0_init), 0.0), 1.0)
    gs = g(s)
    if gs == 0.0:
        return solve(s)
    direction = -1.0 if gs > 0 else 1.0
    if (s == 0.0 and direction < 0) or (s == 1.0 and direction > 0):
        return solve(s)
    step = 0.02
    while True:
        s_new = min(max(s + direction * step, 0.0), 1.0)
        g_new = g(s_new)
        if np.sign(g_new) != np.sign(gs):
            a, b = sorted((s, s_new))
            root = optimize.brentq(g, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps)
            return solve(root)
        if s_new in (0.0, 1.0):
            return solve(s_new)
        s, gs, step = s_new, g_new, 2.0 * step


def richardson(f_coarse, f_fine, ratio=2, order=2):
    """Richardson extrapolation of two results with mesh ratio ``ratio`` and error order."""
    return f_fine + (f_fine - f_coarse) / (ratio**order - 1)


def observed_order(f1, f2, f3, ratio=2):
    """Observed convergence order from three results on meshes refined by ``ratio``."""
    return math.log(abs((f1 - f2) / (f2 - f3))) / math.log(ratio)
