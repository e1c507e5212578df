"""Physical units: stiffness, elastocapillary length, w and its inverses, the paper's estimates."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

from jaxhair import units as u

# A plausible 3D hair array (SI): polymer pillars, water.
E, A, GAMMA, L, DY = 2.0e6, 15e-6, 0.072, 0.8e-3, 120e-6


def test_second_moment_and_stiffness_formulas():
    assert float(u.second_moment_of_area(2.0, "round")) == pytest.approx(math.pi * 16 / 4)
    assert float(u.second_moment_of_area(2.0, "square")) == pytest.approx(16 / 12)
    # the paper's K = (1/4) pi E a^4 and (1/12) E a^4
    assert float(u.bending_stiffness(E, A, "round")) == pytest.approx(0.25 * math.pi * E * A**4)
    assert float(u.bending_stiffness(E, A, "square")) == pytest.approx(E * A**4 / 12)
    assert float(u.sheet_stiffness(E, A)) == pytest.approx(E * A**3 / 12)


def test_two_d_and_three_d_definitions_coincide_for_a_row_of_hairs():
    """w = sqrt(gamma Dy/K) L (3D) equals the 2D sqrt(gamma/K') L with K' = K/Dy, and
    w = L / lambda with either elastocapillary length."""
    for shape in u.SHAPES:
        K = u.bending_stiffness(E, A, shape)
        w3 = float(u.flexibility(E, A, GAMMA, L, DY, shape))
        assert w3 == pytest.approx(math.sqrt(GAMMA * DY / float(K)) * L, rel=1e-14)
        assert float(u.flexibility_2d(K / DY, GAMMA, L)) == pytest.approx(w3, rel=1e-14)
        assert float(L / u.elastocapillary_length_3d(K, GAMMA, DY)) == pytest.approx(w3, rel=1e-14)
        assert float(L / u.elastocapillary_length(K / DY, GAMMA)) == pytest.approx(w3, rel=1e-14)


def test_dimensional_consistency():
    """Scaling every length by c and E by 1/c leaves w invariant (w is dimensionless: K ~ E a^4
    ~ c^3, gamma Dy L^2 ~ c^3), while lambda scales by c; E for a target w scales by 1/c."""
    for c in (1e-3, 7.0):
        for shape in u.SHAPES:
            w1 = float(u.flexibility(E, A, GAMMA, L, DY, shape))
            w2 = float(u.flexibility(E / c, c * A, GAMMA, c * L, c * DY, shape))
            assert w2 == pytest.approx(w1, rel=1e-13)
        K = u.bending_stiffness(E, A)
        lam = float(u.elastocapillary_length_3d(K, GAMMA, DY))
        K_c = u.bending_stiffness(E / c, c * A)
        assert float(u.elastocapillary_length_3d(K_c, GAMMA, c * DY)) == pytest.approx(c * lam)
        e1 = float(u.youngs_modulus_for_flexibility(1.3, A, GAMMA, L, DY))
        e2 = float(u.youngs_modulus_for_flexibility(1.3, c * A, GAMMA, c * L, c * DY))
        assert e2 == pytest.approx(e1 / c, rel=1e-13)
    # w0 = sqrt(L/Dx) only depends on the ratio
    assert float(u.critical_flexibility(2.0, 0.5)) == pytest.approx(2.0)
    assert float(u.critical_flexibility(2e-3, 0.5e-3)) == pytest.approx(2.0)


@pytest.mark.parametrize("shape", u.SHAPES)
def test_round_trips(shape):
    w = u.flexibility(E, A, GAMMA, L, DY, shape)
    assert float(u.youngs_modulus_for_flexibility(w, A, GAMMA, L, DY, shape)) == pytest.approx(
        E, rel=1e-13
    )
    assert float(u.hair_length_for_flexibility(w, E, A, GAMMA, DY, shape)) == pytest.approx(
        L, rel=1e-13
    )
    for target in (0.3, 1.0, 4.2):
        e = u.youngs_modulus_for_flexibility(target, A, GAMMA, L, DY, shape)
        assert float(u.flexibility(e, A, GAMMA, L, DY, shape)) == pytest.approx(target, rel=1e-13)
        ell = u.hair_length_for_flexibility(target, E, A, GAMMA, DY, shape)
        assert float(u.flexibility(E, A, GAMMA, ell, DY, shape)) == pytest.approx(target, rel=1e-13)
    d = u.spacing_for_modulus(E, GAMMA, L, A)
    w0 = u.critical_flexibility(L, d)
    assert float(u.flexibility(E, A, GAMMA, L, d, "round")) == pytest.approx(float(w0), rel=1e-13)
    d_paper = u.spacing_for_modulus(E, GAMMA, L, A, exact=False)
    assert float(u.paper_modulus_estimate(GAMMA, d_paper, L, A)) == pytest.approx(E, rel=1e-13)


def test_differentiable_and_jittable():
    """d w / d E = -w / (2E) (w ~ E^-1/2); works under jit."""
    g = jax.grad(lambda e: u.flexibility(e, A, GAMMA, L, DY))(E)
    w = float(u.flexibility(E, A, GAMMA, L, DY))
    assert float(g) == pytest.approx(-w / (2 * E), rel=1e-12)
    jitted = jax.jit(lambda e: u.flexibility(e, A, GAMMA, L, DY, "square"))
    assert float(jitted(E)) == pytest.approx(float(u.flexibility(E, A, GAMMA, L, DY, "square")))


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: u.flexibility(-1.0, A, GAMMA, L, DY), "E"),
        (lambda: u.flexibility(E, 0.0, GAMMA, L, DY), "a"),
        (lambda: u.flexibility(E, A, float("nan"), L, DY), "gamma"),
        (lambda: u.flexibility(E, A, GAMMA, -L, DY), "L"),
        (lambda: u.flexibility(E, A, GAMMA, L, np.array([DY, -1.0])), "Dy"),
        (lambda: u.youngs_modulus_for_flexibility(0.0, A, GAMMA, L, DY), "w"),
        (lambda: u.elastocapillary_length(-2.0, GAMMA), "K_per_depth"),
        (lambda: u.critical_flexibility(L, float("inf")), "Dx"),
    ],
)
def test_validation_names_parameter_value_and_range(call, name):
    with pytest.raises(ValueError, match=rf"^{name} = .* outside the allowed range \(0, inf\)"):
        call()


def test_shape_validation():
    with pytest.raises(ValueError, match="shape = 'hexagonal' is not allowed"):
        u.bending_stiffness(E, A, "hexagonal")


def test_ladys_mantle_estimate():
    """E ~ gamma D^2 L / a^4 with the printed D = 0.5 um is ~1.75 kPa, not 100 MPa; 100 MPa needs
    D ~ 0.12 mm (0.106 mm with K = pi E a^4/4); the printed spacing is geometrically impossible."""
    est = u.ladys_mantle_estimate()
    v = est.values
    assert v["E_printed_formula_at_printed_D"] == pytest.approx(0.07 * (0.5e-6) ** 2 * 1e-3 / 1e-20)
    assert v["E_printed_formula_at_printed_D"] == pytest.approx(1750.0, rel=1e-12)
    assert v["E_exact_at_printed_D"] == pytest.approx(1750.0 * 4 / math.pi, rel=1e-12)
    assert v["D_for_E_printed_formula"] == pytest.approx(math.sqrt(1e8 * 1e-20 / 7e-5), rel=1e-12)
    assert v["D_for_E_printed_formula"] == pytest.approx(119.5e-6, rel=1e-3)
    assert v["D_for_E_printed_exact"] == pytest.approx(105.9e-6, rel=1e-3)
    assert v["E_formula_at_D_0.5mm"] == pytest.approx(1.75e9, rel=1e-12)
    assert v["w0_at_printed_D"] == pytest.approx(math.sqrt(2000.0), rel=1e-12)
    assert v["a_over_Dy_at_printed_D"] == pytest.approx(20.0)
    assert est.printed["E"] / v["E_printed_formula_at_printed_D"] > 5e4  # does not follow
    assert "misprint" in est.verdict


def test_hema_posts_estimate():
    """The 3D definition gives w = 1.45 (not the printed 0.5); a continuous wall of thickness a
    gives 0.65; w0 = sqrt(L/d) = 1 holds."""
    est = u.hema_posts_estimate()
    v = est.values
    K = 0.5e6 * (100e-6) ** 4 / 12
    assert v["K"] == pytest.approx(K, rel=1e-12)
    assert v["w_3d"] == pytest.approx(math.sqrt(0.07 * 500e-6 / K) * 500e-6, rel=1e-12)
    assert v["w_3d"] == pytest.approx(1.449, abs=1e-3)
    assert v["w_2d_K_per_depth_K_over_d"] == pytest.approx(v["w_3d"], rel=1e-12)
    assert v["w_2d_wall_thickness_a"] == pytest.approx(0.648, abs=1e-3)
    assert v["w0"] == pytest.approx(1.0, rel=1e-12)
    assert v["w0_if_d_is_gap"] == pytest.approx(math.sqrt(5 / 6), rel=1e-12)
    assert v["E_for_w_printed_3d"] == pytest.approx(0.5e6 * (v["w_3d"] / 0.5) ** 2, rel=1e-12)
    assert v["L_for_w_printed_3d"] == pytest.approx(500e-6 * 0.5 / v["w_3d"], rel=1e-12)
    assert v["Dy_for_w_printed_3d"] < 100e-6  # smaller than the post itself
    assert abs(v["w_3d"] - est.printed["w"]) > 0.9
