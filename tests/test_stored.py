"""The drivers' stored programs (jaxhair.stored) give the library functions' answers.

Each stored function is compared with the jitted library computation it wraps, at one point
under pressure (the scene of the `laplace.png` panels), field by field. Tolerance 1e-12 (relative
and absolute): the same arithmetic, lowered through jax.export instead of jit, may fuse and so
round differently (measured differences ~1e-14). The mechanism itself (kept on disk, loaded not
traced in a new process) is tested in tests/test_programs.py.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import discrete, minimise, stability, stored, suspended
from jaxhair.params import HairParams, Scene

SCENE = Scene("P1", tilted=True, pressure=True)
TOL = dict(rtol=1e-12, atol=1e-12)


def _params(theta_deg, w, pressure=0.2):
    return HairParams(
        theta=jnp.asarray(np.radians(theta_deg)), w=jnp.asarray(w), D=jnp.asarray(2.0),
        omega=jnp.asarray(0.0), a_over_dy=jnp.asarray(0.0), pressure=jnp.asarray(pressure),
    )  # fmt: skip


def _assert_fields_close(got, ref):
    for name, a in got._asdict().items():
        assert isinstance(a, np.ndarray), name  # numpy: no further device programs
        np.testing.assert_allclose(a, np.asarray(getattr(ref, name)), err_msg=name, **TOL)


@pytest.mark.parametrize("w", [2.0, 2.6])  # straight (w < w_B = 2.48) and buckled F
def test_f_state_matches_the_library(w):
    mesh = suspended.f_mesh(16)
    p = _params(160.0, w)
    got = stored.f_state(SCENE, p, mesh)
    ref = jax.jit(suspended.f_state, static_argnums=(0, 2))(SCENE, p, mesh)
    _assert_fields_close(got, ref)
    assert bool(got.metastable) and bool(got.converged)


def test_discrete_point_and_profile_match_the_library():
    mesh = discrete.mesh(16, n_lower=8)
    p = _params(120.0, 2.6)
    options = dataclasses.replace(minimise.default_options(), hessian_check="none")
    cl, y, psi_tip = stored.discrete_point(SCENE, p, mesh, 0.5, options=options)
    res = minimise.minimise(SCENE, p, mesh, stability.exact_start(SCENE, p, mesh, 0.5),
                            options=options)  # fmt: skip
    ref = stability.classify(SCENE, p, mesh, res)
    _assert_fields_close(cl, ref)
    np.testing.assert_allclose(y, np.asarray(res.y), **TOL)
    ob = discrete.observables(y=res.y, scene=SCENE, params=p, mesh=mesh)
    np.testing.assert_allclose(psi_tip, np.asarray(ob.psi_tip), **TOL)
    x, z, s0 = stored.profile(SCENE, p, mesh, y)
    x_ref, z_ref = discrete.rule_positions(y=res.y, scene=SCENE, params=p, mesh=mesh)
    np.testing.assert_allclose(x, np.asarray(x_ref), **TOL)
    np.testing.assert_allclose(z, np.asarray(z_ref), **TOL)
    np.testing.assert_allclose(s0, np.asarray(ob.s0), **TOL)
    # the start matters: from the straight guess instead of the exact shape, the same program
    # (a traced flag) runs, and it still finds a converged state
    cl2, _, _ = stored.discrete_point(SCENE, p, mesh, 0.5, exact_start=False, options=options)
    assert bool(cl2.converged)


@pytest.mark.parametrize(
    "point, certified",
    [
        ((np.radians(70.0), 1.5, 2.0), True),  # the README's `jaxhair point` example
        ((1.728877853076659, 1.7966590997444616, 0.7509895659103019), False),  # small D
    ],
)
def test_equilibria_matches_the_library(point, certified, monkeypatch):
    """stored.equilibria answers from the Newton path where it certifies the point and from
    the bracketed solver's program where not: either way the library's analytic.equilibria,
    flags equal, numbers to 1e-12 except d theta_eq / d s0 (1e-8 relative: the bracketed
    slope comes through its multisection-solved z; measured 1e-10 on random points).

    Which program answered is read from the stored programs it ran (a spy on
    programs.run_stored): the Newton path's own ``certified`` output, then the bracketed
    program exactly where that is False (a separately jitted equilibria_newton for the flag
    compiled the Newton path a second time)."""
    from jaxhair import analytic, programs

    ran = []
    run_stored = programs.run_stored

    def spy(key, fun, *args):
        out = run_stored(key, fun, *args)
        ran.append((key, out))
        return out

    monkeypatch.setattr(programs, "run_stored", spy)
    scene = Scene("P1")
    th, w, D = point
    # leaf types as the command builds them (tests/test_sweep.py, tests/test_fast_core.py): one
    # compiled analytic.equilibria for both points and those files (persistent cache)
    p = HairParams(*(jnp.asarray(float(x)) for x in (th, w, D, 0.0, 0.0)))
    got = stored.equilibria(scene, p)
    keys = [k.split("/")[0] for k, _ in ran]
    assert keys[0] == "stored.equilibria_newton"
    assert bool(np.asarray(ran[0][1]["certified"])) == certified
    assert keys[1:] == ([] if certified else ["stored.equilibria"])
    ref = analytic.equilibria(scene, p)
    assert np.asarray(ref.valid).any()
    for name, a in got._asdict().items():
        assert isinstance(a, np.ndarray), name
        b = np.asarray(getattr(ref, name))
        if a.dtype == bool or np.issubdtype(a.dtype, np.integer):
            np.testing.assert_array_equal(a, b, err_msg=name)
        elif name == "dtheta_ds0":
            np.testing.assert_allclose(a, b, rtol=1e-8, err_msg=name)
        else:
            np.testing.assert_allclose(a, b, err_msg=name, **TOL)
