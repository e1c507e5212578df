"""Batched phase-diagram sweeps over (theta, w) grids: chunked, resumable, sharded.

The analytic verdict at a grid point uses the fact that the fixed-s0 shape does not depend on
theta: for each w, theta_eq(s0), alpha - psi_tip and the theta-free part of F(s0) are computed once
on a fine s0 grid, and every theta of the row is then read off by interpolation (a stable
equilibrium is an upward crossing of theta_eq(s0) = theta, paper eq. stabilityYoung; it is pinned
if alpha - psi_tip < theta_pin, eq. depin). This costs one row of shape solves per w instead of a
root search per point, so a 101 x 101 map takes seconds.
"""

from __future__ import annotations

import math
import os
import sys
import time
from functools import partial
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import analytic
from jaxhair.params import HairParams, Scene, root_angle, wetting_angles


class AnalyticVerdict(NamedTuple):
    """Analytic metastability at each grid point (arrays of the grid's shape).

    Attributes:
        partial_metastable: a stable, pinned interior equilibrium of the scene's state exists.
        s0: its contact point (the lowest-energy one if several), NaN if none.
        energy: its free energy F(s0) [gamma L], NaN if none.
        suspended_metastable: F (s0 = 1) is a one-sided minimum, theta_shape > pi/2 + Omega.
        n_equilibria: number of interior equilibria (stable or not) found on the s0 grid.
    """

    partial_metastable: jax.Array
    s0: jax.Array
    energy: jax.Array
    suspended_metastable: jax.Array
    n_equilibria: jax.Array


def _row_profile(scene, w, D, omega, s0):
    """theta_eq, alpha - psi_tip and the theta-free energy F(s0) + (1 - s0) cos theta on s0."""
    p = HairParams(theta=jnp.zeros_like(w), w=w, D=D, omega=omega)
    sc = Scene(scene.state, tilted=scene.state == "P1")  # P2 needs vertical roots
    sh = analytic.shape_fixed_s0(sc, p, s0)
    teq = jnp.where(sh.ok, jnp.pi - sh.alpha + sh.psi0, jnp.nan)
    f0 = analytic.free_energy(sc, HairParams(jnp.pi / 2, w, D, omega), s0)  # cos(pi/2) = 0
    return teq, sh.alpha - sh.psi_tip, f0


def _point_verdict(teq, beta, f0, s0, theta_shape, theta_pin, omega):
    v = teq - theta_shape
    up = (v[:-1] < 0) & (v[1:] >= 0)  # upward crossing: d theta_eq/d s0 > 0, stable
    crossing = ((v[:-1] < 0) != (v[1:] < 0)) & jnp.isfinite(v[:-1] + v[1:])
    frac = jnp.clip(v[:-1] / jnp.where(v[:-1] == v[1:], 1.0, v[:-1] - v[1:]), 0.0, 1.0)

    def lerp(a):
        return a[:-1] + frac * (a[1:] - a[:-1])

    s_star = lerp(s0)
    pinned = lerp(beta) < theta_pin
    energy = lerp(f0) - (1.0 - s_star) * jnp.cos(theta_shape)
    interior = (s_star > 1e-9) & (s_star < 1.0 - 1e-9)
    good = up & crossing & pinned & interior & jnp.isfinite(energy)
    best = jnp.argmin(jnp.where(good, energy, jnp.inf))
    found = jnp.any(good)
    return AnalyticVerdict(
        partial_metastable=found,
        s0=jnp.where(found, s_star[best], jnp.nan),
        energy=jnp.where(found, energy[best], jnp.nan),
        suspended_metastable=theta_shape > 0.5 * jnp.pi + omega,
        n_equilibria=jnp.sum(crossing & interior),
    )


@partial(jax.jit, static_argnums=0, static_argnames=("n_s0",))
def analytic_verdict_grid(scene: Scene, params: HairParams, *, n_s0: int = 257) -> AnalyticVerdict:
    """Analytic verdict on a grid: ``params.w`` (and D, omega, a/Dy) of shape ``(n_w,)`` or
    scalar, ``params.theta`` of shape ``(n_theta,)``; the result has shape ``(n_w, n_theta)``.
    The s0 grid of ``n_s0`` points gives s0 to O(1/n_s0^2) by linear interpolation."""
    theta = jnp.atleast_1d(jnp.asarray(params.theta, float))
    w = jnp.atleast_1d(jnp.asarray(params.w, float))
    D, omega, a = (
        jnp.broadcast_to(jnp.asarray(x, float), w.shape)
        for x in (params.D, root_angle(scene, params), params.a_over_dy)
    )
    s0 = jnp.linspace(0.0, 1.0, n_s0, dtype=w.dtype)

    def row(w_, D_, om_, a_):
        teq, beta, f0 = _row_profile(scene, w_, D_, om_, s0)
        th_shape, th_pin = wetting_angles(scene, HairParams(theta, w_, D_, om_, a_))
        return jax.vmap(lambda ts, tp: _point_verdict(teq, beta, f0, s0, ts, tp, om_))(
            th_shape, th_pin
        )

    return jax.vmap(row)(w, D, omega, a)


# ---------------------------------------------------------------- chunked, resumable driver


class Progress:
    """A minimal text progress bar on stderr (no dependency): ``with Progress(n) as bar:``."""

    def __init__(self, total, label="sweep", enabled=True, stream=None):
        self.total, self.label, self.enabled = total, label, enabled
        self.stream = stream or sys.stderr
        self.done, self.t0 = 0, time.perf_counter()

    def __enter__(self):
        self._draw()
        return self

    def update(self, n=1):
        self.done += n
        self._draw()

    def _draw(self):
        if not self.enabled:
            return
        frac = self.done / max(self.total, 1)
        bar = "#" * int(30 * frac)
        dt = time.perf_counter() - self.t0
        eta = dt / frac - dt if frac > 0 else float("nan")
        self.stream.write(
            f"\r{self.label} [{bar:<30}] {self.done}/{self.total} {dt:5.0f} s, eta {eta:5.0f} s"
        )
        self.stream.flush()

    def __exit__(self, *exc):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def sweep_analytic(
    scene: Scene,
    theta,
    w,
    D=2.0,
    omega=0.0,
    a_over_dy=0.0,
    *,
    chunk: int = 16,
    out_dir=None,
    progress: bool = True,
    n_s0: int = 257,
):
    """Analytic verdicts on the grid ``theta`` (1D, rad) x ``w`` (1D), in chunks of ``chunk`` w
    rows. With ``out_dir`` every finished chunk is saved (atomically) as ``chunk_XXXX.npz``
    and an interrupted sweep resumes from the chunks already there. Returns a dict of
    ``(n_w, n_theta)`` numpy arrays."""
    theta = np.asarray(theta, float)
    w = np.asarray(w, float)
    n_chunks = math.ceil(len(w) / chunk)
    parts = []
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
    with Progress(n_chunks, "analytic sweep", enabled=progress) as bar:
        for c in range(n_chunks):
            rows = slice(c * chunk, min((c + 1) * chunk, len(w)))
            path = None if out_dir is None else Path(out_dir) / f"chunk_{c:04d}.npz"
            if path is not None and path.exists():
                with np.load(path) as saved:
                    part = {k: saved[k] for k in saved.files}
            else:
                w_rows = np.pad(w[rows], (0, chunk - (rows.stop - rows.start)), mode="edge")
                p = HairParams(
                    theta=jnp.asarray(theta),
                    w=jnp.asarray(w_rows),
                    D=D,
                    omega=omega,
                    a_over_dy=a_over_dy,
                )
                verdict = analytic_verdict_grid(scene, p, n_s0=n_s0)
                n = rows.stop - rows.start
                part = {k: np.asarray(v)[:n] for k, v in verdict._asdict().items()}
                if path is not None:
                    tmp = path.with_suffix(".tmp.npz")
                    np.savez(tmp, **part)
                    os.replace(tmp, path)
            parts.append(part)
            bar.update()
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
