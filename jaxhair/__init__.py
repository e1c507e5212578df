"""jaxhair: differentiable elastocapillary wetting of hairy surfaces in JAX.

Reproduces and extends Blow & Yeomans, "Superhydrophobicity on hairy surfaces": elastic hairs
supporting a liquid interface in partially suspended states. Lengths are in units of the hair
length L, energies in gamma L per hair, angles in radians. jaxhair never enables float64 itself;
call ``jax.config.update("jax_enable_x64", True)`` for double precision.
"""

import importlib

from jaxhair import (
    analytic,
    apparent,
    batching,
    boundaries,
    chain,
    chain_energy,
    closed_forms,
    design,
    discrete,
    drop,
    elastica,
    elliptic,
    extrapolate,
    fast_equilibria,
    hessian,
    implicit,
    laplace,
    minimise,
    newton,
    precision,
    pressure,
    programs,
    results,
    runtime,
    stability,
    suspended,
    sweep,
    units,
    verdicts,
)
from jaxhair.analytic import (
    Equilibria,
    Geometry,
    Shape,
    collapsed_energy,
    equilibria,
    free_energy,
    hair_curve,
    hair_geometry,
    psi_profile,
    shape_failure_reason,
    shape_fixed_s0,
    suspended_energy,
    theta_eq,
    unzipped_energy,
)
from jaxhair.apparent import ApparentAngle, apparent_angle
from jaxhair.boundaries import (
    Curve,
    collapse_curve,
    critical_point,
    depinning_curve,
    fold_curve,
    suspended_limit,
    unzip_collapse_curve,
)
from jaxhair.closed_forms import (
    anti_cassie_angle,
    buckling_w,
    cassie_angle,
    critical_w,
    cusp,
    depinning_rhs,
    depinning_w,
    laplace_beta,
    rigid_inclined_s0,
    young_from_anti_cassie,
    young_from_cassie,
)
from jaxhair.discrete import Mesh, mesh
from jaxhair.elliptic import ellipe, ellipeinc, ellipj, ellipk, ellipkinc
from jaxhair.extrapolate import ExtrapolatedResult
from jaxhair.fast_equilibria import equilibria_fast
from jaxhair.implicit import ImplicitSolution, implicit_y, minimise_differentiable
from jaxhair.minimise import MinimiseResult, SolverOptions, default_options, failure_reason
from jaxhair.newton import NewtonOptions, minimise_newton
from jaxhair.params import HairParams, Scene, make_params
from jaxhair.precision import Float32VerdictWarning
from jaxhair.results import RESULTS, STATES, outcome, state_name
from jaxhair.stability import Classification, classify, discrete_verdict_grid, free_hessian
from jaxhair.verdicts import AnalyticVerdict, analytic_verdict_grid

__version__ = "0.1.0"

__all__ = [
    "RESULTS",
    "STATES",
    "AnalyticVerdict",
    "ApparentAngle",
    "Classification",
    "Curve",
    "Equilibria",
    "ExtrapolatedResult",
    "Float32VerdictWarning",
    "Geometry",
    "HairParams",
    "ImplicitSolution",
    "Mesh",
    "MinimiseResult",
    "NewtonOptions",
    "Scene",
    "Shape",
    "SolverOptions",
    "analytic",
    "analytic_verdict_grid",
    "anti_cassie_angle",
    "apparent",
    "apparent_angle",
    "batching",
    "boundaries",
    "buckling_w",
    "cassie_angle",
    "chain",
    "chain_energy",
    "classify",
    "closed_forms",
    "collapse_curve",
    "collapsed_energy",
    "critical_point",
    "critical_w",
    "cusp",
    "default_options",
    "depinning_curve",
    "depinning_rhs",
    "depinning_w",
    "design",
    "drop",
    "discrete",
    "discrete_verdict_grid",
    "dynamics",
    "ellipe",
    "ellipeinc",
    "ellipj",
    "ellipk",
    "ellipkinc",
    "elastica",
    "elliptic",
    "equilibria",
    "equilibria_fast",
    "extrapolate",
    "fast_equilibria",
    "failure_reason",
    "fold_curve",
    "free_energy",
    "free_hessian",
    "hair_curve",
    "hair_geometry",
    "hessian",
    "implicit",
    "implicit_y",
    "laplace",
    "laplace_beta",
    "make_params",
    "mesh",
    "minimise",
    "minimise_newton",
    "newton",
    "minimise_differentiable",
    "outcome",
    "precision",
    "programs",
    "pressure",
    "psi_profile",
    "results",
    "runtime",
    "rigid_inclined_s0",
    "shape_failure_reason",
    "shape_fixed_s0",
    "stability",
    "state_name",
    "suspended_energy",
    "suspended",
    "suspended_limit",
    "sweep",
    "theta_eq",
    "units",
    "unzip_collapse_curve",
    "unzipped_energy",
    "verdicts",
    "young_from_anti_cassie",
    "young_from_cassie",
]


def __getattr__(name):
    # jaxhair.dynamics imports diffrax (0.4 s of a 1.5 s start-up): it is loaded on first use,
    # so that `import jaxhair` (and every `jaxhair` command but `dynamics`) does not pay for it
    if name in _LAZY:
        return importlib.import_module(f"jaxhair.{name}")
    raise AttributeError(f"module 'jaxhair' has no attribute {name!r}")


_LAZY = ("dynamics",)
