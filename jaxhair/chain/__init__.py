"""A periodic chain of independently bending hairs, and the stability of its periodic states
against perturbations of every wavelength along the row (paper, end of Sec. Singlets).

Model (2D; lengths in L, energies in gamma L, angles in rad; PHYSICS.md conventions). Hairs
n = 0 .. M-1 are rooted at (n D, 0), periodic (hair M is hair 0 shifted by M D). Hair n has its
own tangent angle psi_n(s), clamped at psi_n(0) = Omega. Gap n (between hairs n and n+1) holds a
straight interface from arc length a_n on hair n (its right side) to arc length b_n on hair n+1
(its left side); s = 1 is the tip. With r_n(s) the position relative to hair n's root,

    E = sum_n (1/(2 w^2)) int_0^1 psi_n'^2 ds                              (bending)
      + sum_n (|Lambda_n| - D),   Lambda_n = r_{n+1}(b_n) + D e_x - r_n(a_n)  (interface)
      - cos(theta) sum_n [(1 - a_n) + (1 - b_{n-1})]                      (wetted hair sides)

relative to the fully suspended state F (a = b = 1, straight hairs). The liquid lies above each
interface, so hair n is wet on its right side above a_n and on its left side above b_{n-1}.
A *flooded* gap (the lower gaps of the unzipped state U) has no interface: liquid fills it down
to the substrate, its contacts sit at the roots (a = b = 0) and it contributes -D (1 + cos theta)
in place of |Lambda| - D. With ``ChainSpec.three_d`` theta in the energy is the Cassie angle and
the pinning test uses the anti-Cassie angle (:func:`jaxhair.params.wetting_angles`).

Contacts and bounds. Each gap end is statically ``"tip"`` (pinned at s = 1, the bound a, b <= 1
active) or ``"free"`` (a variable in (0, 1)). A pinned contact is a KKT bound: the state is a
minimum only if the multiplier has the right sign, dE/da < 0 at a = 1. In 2D
dE/da = cos(theta) - cos(beta), beta the angle between the interface's pull on the tip and the hair
tangent there (alpha - psi_tip for P1, pi/2 - psi_tip for the doublet), so the sign condition is
the Gibbs criterion beta < theta (paper eq. depin); :func:`pinning` returns theta_pin - beta. At a
strongly active bound the critical cone has da = 0, so second-order stability involves the free
variables only, and the Hessian below is taken in those.

Cells. :func:`p1_spec` (M = 1, gap (tip, free): the singlet, b = s0), :func:`p2_spec` (M = 2,
gap 0 (tip, tip), gap 1 (free, free): the doublet with mirror-image hairs), :func:`q1_spec`
(both contacts free: Q1), :func:`u_spec` (the doublet with its s0-gap flooded: U), or any
:class:`ChainSpec`; F is ``ChainSpec((Gap("tip", "tip"),), ((n,),))``. A chain is ``K`` copies
of a cell; its variables are an array ``(K, spec.n_vars)``.

Discretisation. Each hair is cut at its free contacts (0, 1 or 2; with two, ``ChainSpec.lower``
says statically whose is lower) into pieces with a static number of uniform segments each. The
pieces move with the contacts, so every contact is a node and the energy is smooth in it. psi is
piecewise linear; the bending term sum dpsi^2/(2 w^2 h) is exact for it; positions use the
midpoint rule (tangent at the mean angle of each segment), O(h^2); with one hair per cell the
energy is exactly :func:`jaxhair.discrete.energy` with ``rule="midpoint"``. Variables per hair:
its free contact coordinates (plain arc length, lower first), then one scaled curvature
q_i = dpsi_i / sqrt(h_i) per segment (PHYSICS.md), so the bending Hessian is I/w^2 on any mesh and
the Hessian's eigenvalues are those of the second variation in the metric int dpsi'^2 ds + dc^2,
which converge as N grows. Limits: a free contact must stay strictly inside its interval
(0 < c_lower < c_upper < 1); it cannot reach a bound or pass the other contact (switching a
contact between ``"free"`` and ``"tip"`` is another static spec); hairs are not checked for
crossing each other, nor (without pressure) for crossing the interface.

Laplace pressure (``ChainSpec.pressure``; P = p L / gamma, module :mod:`jaxhair.pressure`). Every
interface is the arc of radius 1/P on its chord, bulging into the gas for P > 0, and the energy
adds -P x (liquid area). With the area measured from a fixed level, gap n contributes

    c g(c P / 2) + P int_path z dx - [D g(P D / 2) + P D cos(Omega)]      (in place of |Lambda| - D)

where c is the chord, c g(cP/2) = arc length - P x (arc-chord area) (:func:`jaxhair.pressure.
arc_energy`), and the path bounds the liquid from below: from the tip of hair n down its wetted
right side to a_n, along the chord, up the wetted left side of hair n + 1 to its tip (for a
flooded gap: down hair n to its root, along the substrate, up hair n + 1; plus -D cos(theta)).
The bracket is F's value (straight hairs, arcs between the tips). The pressure loads on wetted
hair sides and tips come from autodiff of this energy; with one hair per cell it is exactly
:func:`jaxhair.discrete.energy` of ``Scene(pressure=True)`` with ``rule="midpoint"``. The Gibbs
margins use the arc's tangent at each end (turned from the chord by arcsin(c P / 2) towards the
bulge), and :func:`stability` also asks that every arc stays inside its gap (crossing no hair,
no end on a hair's dry side: :func:`gap_arcs_clear`) and above the substrate
(:func:`gap_floods`: the sag transition, after which that gap floods).

Stability. The chain energy is sum_c f(X_c, X_{c+1}), f the energy of cell c (its hairs and
gaps, the last gap reaching the first hair of cell c + 1), so at a periodic state its Hessian is
block-circulant with nearest-cell coupling and block-diagonalises over Bloch wavenumbers k (per
cell) into

    H(k) = A + Z + C e^{ik} + C^T e^{-ik},     [[A, C], [C^T, Z]] = Hessian of f(X, Y) at X = Y.

A chain of K cells has exactly the spectra of H(2 pi j / K), j = 0 .. K-1. k = 0 is the periodic
problem (for P1 the single-hair test d theta_eq/d s0 > 0); H(-k) = conj(H(k)), so k in [0, pi]
suffices; H(0) and H(pi) are real.

Package layout (one job per module; everything public is re-exported here):

* :mod:`jaxhair.chain.cell` -- the cell's static structure, geometry and energy.
* :mod:`jaxhair.chain.pinning` -- Gibbs margins, arcs inside their gaps, flooding.
* :mod:`jaxhair.chain.periodic` -- periodic states from the exact solutions, Newton polishes.
* :mod:`jaxhair.chain.bloch` -- Hessians, Bloch blocks and spectra, the stability verdict.
* :mod:`jaxhair.chain.drivers` -- batched drivers, F and U, the critical point under pressure.
* :mod:`jaxhair.chain.fixed_mesh` -- the chain energy of the dynamics (per-gap moving contacts on
  a fixed mesh, flooding); also importable as :mod:`jaxhair.chain_energy`.
"""

from __future__ import annotations

from jaxhair.chain.bloch import (
    Stability,
    bloch_hessian,
    bloch_spectrum,
    cell_blocks,
    chain_hessian,
    chain_wavenumbers,
    contacts_ok,
    edge_spectra,
    stability,
    verdict,
    wavenumbers,
)
from jaxhair.chain.cell import (
    ChainSpec,
    Contact,
    Gap,
    HairGeometry,
    HairLayout,
    cell_energy,
    energy,
    f_spec,
    geometry,
    p1_spec,
    p2_spec,
    q1_spec,
    replicate,
    u_spec,
)
from jaxhair.chain.drivers import (
    CriticalPoint,
    edges_at_contact,
    f_stability,
    from_u_start,
    periodic_stability,
    pressure_critical_point,
    stability_at_contact,
    stability_at_theta,
    u_stability,
)
from jaxhair.chain.periodic import (
    Polished,
    encode_hair,
    from_analytic,
    from_f_solution,
    node_arclengths,
    polish,
    polish_at_contacts,
)
from jaxhair.chain.pinning import (
    gap_arcs_clear,
    gap_floods,
    pinning,
)

__all__ = [
    "ChainSpec",
    "CriticalPoint",
    "Contact",
    "Gap",
    "HairGeometry",
    "HairLayout",
    "Polished",
    "Stability",
    "bloch_hessian",
    "bloch_spectrum",
    "cell_blocks",
    "cell_energy",
    "chain_hessian",
    "chain_wavenumbers",
    "contacts_ok",
    "edge_spectra",
    "edges_at_contact",
    "encode_hair",
    "energy",
    "f_spec",
    "f_stability",
    "from_analytic",
    "from_f_solution",
    "from_u_start",
    "gap_arcs_clear",
    "gap_floods",
    "geometry",
    "node_arclengths",
    "p1_spec",
    "p2_spec",
    "periodic_stability",
    "pinning",
    "polish",
    "polish_at_contacts",
    "pressure_critical_point",
    "q1_spec",
    "replicate",
    "stability",
    "stability_at_contact",
    "stability_at_theta",
    "u_spec",
    "u_stability",
    "verdict",
    "wavenumbers",
]
