"""A 2D drop of finite size on a finite row of elastic hairs: its apparent contact angles, its
Laplace pressure, where its edges can stay, and the quasi-static hysteresis loop.

Model (2D, per unit depth; lengths in L, areas in L^2, energies in gamma L, P in gamma/L, angles
in rad; PHYSICS.md conventions). A row of M hairs rooted at (n D, 0), clamped at psi = Omega,
each discretised on the fixed mesh of :mod:`jaxhair.chain.fixed_mesh` (scaled curvatures
q (M, N)). A drop of liquid area A sits on the tips of hairs i_left .. i_right. Its free
surface is ONE circular arc (the cap) from the left edge tip to the right one, and every gap
under it is bridged by an arc of the same curvature P, sagging into the gap between the gap's
two contacts: P is the Lagrange multiplier of the area constraint, the drop's Laplace
pressure, and the cap is parametrised by its half-angle phi (P = 2 sin(phi)/c on the edge
chord c), since P alone does not tell a cap from its complement. Each gap's two contacts (a on
hair g, b on hair g + 1, arc lengths, 1 = the tip) are pinned at the tips (F) or slide down
their hair (P1+: b slid, P1-: a slid, P2: both; :data:`GAP_STATES`), where the liquid wets the
hair above them. The energy relative to the dry straight row is

    E = sum_n (1/(2 w^2)) int psi_n'^2 ds + |cap| + sum_{gaps under the drop} |arc_g|
        - cos(theta_Y) sum_{sliding contacts} (1 - s_contact),

minimised over q and the sliding contacts at fixed A: the cap's half-angle is the root
phi*(q, s) of A(q, s, phi) = A (safeguarded Newton; derivatives of every order by the implicit
function theorem), so E(q, s, phi*(q, s)) is an unconstrained function whose gradient is that
of E - P (A - A0) and whose Hessian is the constrained (bordered) Hessian: Newton's method with
it (:func:`solve`) converges quadratically, and its smallest eigenvalue is the stability test.
A sliding contact meets its hair at theta_Y (Young's law, from the stationarity; tested); a
pinned one holds while the Gibbs test at the tip does (below), else the protocols release it,
and a sliding one that climbs back to its tip pins again.

The edges (:func:`margins`). A hair's tip is taken as the vanishing-radius limit of a rounded
end, on which every contact sits where its interface meets the surface at theta_Y (the Gibbs
criterion of the paper's eq. depin for the gaps' ends is this limit too). The left edge (the
right one is its mirror image) then holds while

* theta_top <= theta_Y + pi/2, theta_top the free surface's angle, through the liquid, to the
  tip's inner normal: beyond it the contact passes onto the outer face, and the edge advances;
* chi >= 2 theta_Y - pi, chi the angle through the liquid between the free surface and the edge
  gap's arc at the tip: below it the two contacts meet and the tip dewets (the edge recedes);
* the cap does not touch down on the next, dry hair's tip (advance).

For straight vertical hairs and flat gap arcs these are theta_A = theta_Y + 90 deg (so in 2D a
drop on hydrophobic posts never advances by Gibbs: its cap is a circle through tips at one
height, which never reaches the next tip either) and theta_R = 2 theta_Y - 180 deg. A tilt
Omega shifts the advancing angles to theta_Y + 90 deg -/+ Omega (left/right); bending moves
every tip (the edge hair is pulled toward the drop by the net horizontal force gamma
(cos theta_app + cos(arc angle)), Dev, Dey & Mugele 2019).

Not modelled (flagged, never silently wrong): a gap wetted down to the substrate under the
drop (``floods``: its arc reaches the substrate or a sliding contact the root; C and U under a
drop end a protocol), the edge's path while its contact slides down the outer face (the
protocol jumps straight to the next pinned configuration at the same area), the
substrate-sitting edge, gravity, 3D.
"""

from jaxhair.drop.cap import PHI_MIN, cap_area, cap_curvature, cap_length, gap_arc
from jaxhair.drop.margins import Margins, margins
from jaxhair.drop.model import (
    DropLayout,
    Tips,
    area,
    cap_angle,
    cap_angle_value,
    energy,
    energy_at,
    lagrangian,
    layout,
    pinned_contacts,
    tips,
)
from jaxhair.drop.protocol import (
    GAP_STATES,
    Drop,
    Loop,
    check_drop_args,
    default_span,
    equilibrium,
    hysteresis,
    loop_summary,
    states,
)
from jaxhair.drop.solve import DropResult, solve, solve_batch

__all__ = [
    "GAP_STATES",
    "PHI_MIN",
    "Drop",
    "Loop",
    "check_drop_args",
    "default_span",
    "equilibrium",
    "hysteresis",
    "loop_summary",
    "gap_arc",
    "DropLayout",
    "DropResult",
    "Margins",
    "Tips",
    "area",
    "cap_angle",
    "cap_angle_value",
    "cap_area",
    "cap_curvature",
    "cap_length",
    "energy",
    "energy_at",
    "lagrangian",
    "layout",
    "margins",
    "pinned_contacts",
    "solve",
    "solve_batch",
    "states",
    "tips",
]
