"""Batched phase-diagram sweeps over (theta, w) grids: chunked, resumable, sharded.

The analytic verdict at a grid point uses the fact that the fixed-s0 shape does not depend on
theta: for each w, theta_eq(s0), alpha - psi_tip and the theta-free part of F(s0) are computed once
on a fine s0 grid, and every theta of the row is then read off by interpolation (a stable
equilibrium is an upward crossing of theta_eq(s0) = theta, paper eq. stabilityYoung; it is pinned
if alpha - psi_tip < theta_pin, eq. depin). This costs one row of shape solves per w instead of a
root search per point, so a 101 x 101 map takes seconds (:mod:`jaxhair.verdicts`, re-exported
here). ``mesh`` is always the rod mesh (:func:`jaxhair.discrete.mesh`); the device mesh that
shards the work is ``device_mesh``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import socket
import sys
import time
from functools import partial
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import discrete as discrete_mod
from jaxhair import minimise, results, stability, suspended
from jaxhair.minimise import default_options
from jaxhair.params import (
    HairParams,
    Scene,
    check_segments,
    root_angle,
    validate_params,
)
from jaxhair.verdicts import AnalyticVerdict, analytic_verdict_grid

__all__ = [
    "BATCH_AXIS",
    "DISCRETE_PREFIX",
    "MANIFEST",
    "AnalyticVerdict",
    "Progress",
    "SweepData",
    "analytic_verdict_grid",
    "device_mesh",
    "load_sweep",
    "sharded_call",
    "sweep",
    "sweep_analytic",
]

# ---------------------------------------------------------------- discrete verdicts
#
# The discrete verdict is jaxhair.stability's (discrete_verdict_grid): every point is minimised
# from the exact fixed-s0 shapes at several contact heights plus the F configuration, each
# result is classified from its Hessian on the free variables (KKT test at a bound, Gibbs
# pinning), and the lowest-energy metastable minimum is reported. Here the minimisation, the
# expensive part, runs sharded across devices (:func:`_minimise_block`); the classification
# runs on the gathered results on one device: on XLA:CPU with several devices, executables
# holding the LAPACK eigensolver behind a while loop hung (jax 0.10.2, 2 forced host devices).


def _minimise_block(scene, mesh, options, starts, replicated, batched):
    """Per-device block: minimise every point of the local batch (leaves (B,)) from every
    start (the exact fixed-s0 shape at each s0 in ``starts``, :func:`jaxhair.stability.
    exact_start`). Returns the fields the classification needs, of shape (B, K)."""
    del replicated
    p = batched
    B = p.w.shape[0]
    K = len(starts)
    pk = jax.tree.map(lambda a: jnp.repeat(a, K), p)  # point-major: row b * K + k
    s_all = jnp.tile(jnp.asarray(starts, p.w.dtype), B)
    y0 = jax.vmap(lambda p_, s_: stability.exact_start(scene, p_, mesh, s_))(pk, s_all)
    res = minimise.minimise_batch(scene, pk, mesh, y0, options=options)
    fields = ("y", "s0", "energy", "failure", "iterations")
    return {f: getattr(res, f).reshape((B, K) + getattr(res, f).shape[1:]) for f in fields}


class _Runs(NamedTuple):
    """The fields of a MinimiseResult that :func:`jaxhair.stability.classify` reads."""

    y: jax.Array
    s0: jax.Array
    energy: jax.Array
    failure: jax.Array
    iterations: jax.Array


def _discrete_verdicts(scene, mesh, options, starts, end_tol, device_mesh, p):
    """Discrete verdicts (:class:`jaxhair.stability.DiscreteVerdict`, leaves (B,)) of the flat
    batch ``p``: sharded minimisation, then classification and reduction over the starts."""
    starts = tuple(float(x) for x in starts) + (1.0,)  # the F configuration, as stability does
    runs, n_used = sharded_call(
        ("minimise", scene, mesh, options, starts),
        partial(_minimise_block, scene, mesh, options, starts),
        device_mesh,
        (),
        p,
    )
    K = len(starts)
    pk = jax.tree.map(lambda a: np.repeat(a, K).reshape(-1, K), p)
    cl = stability.classify(scene, pk, mesh, _Runs(**runs), end_tol=end_tol)
    cl = jax.tree.map(np.asarray, cl)
    if scene.pressure:
        cl = _with_f_state(scene, mesh, p, cl)
    return stability.best_over_starts(cl), n_used


@partial(jax.jit, static_argnums=(0, 1))
def _f_states(scene, n_segments, p):
    return jax.vmap(lambda q: suspended.f_state(scene, q, suspended.f_mesh(n_segments)))(p)


def _with_f_state(scene, mesh, p, cl):
    """Under pressure the F configuration is no stationary start (the tip load bends the hairs,
    and beyond Euler's w_B buckles them): its column of ``cl`` is replaced by the discrete F state
    itself (:func:`jaxhair.suspended.f_state`, Newton on the lower curvatures at s0 = 1 with the
    same number of segments), in the classification's terms. F counts as found (state F) where
    it converged, does not buckle, no arc crosses a hair and none reaches the substrate; its KKT
    multiplier, pinning and reason are the F state's (FLOODS: outcome C, the sag transition)."""
    f = jax.tree.map(np.asarray, _f_states(scene, mesh.n_lower + mesh.n_upper, p))
    found = f.converged & (f.min_eigenvalue > 0) & (f.reason != stability.HAIRS_TOUCH)
    found &= f.reason != stability.FLOODS
    interior = results.interior_state(scene.state, scene.tilted, np.asarray(root_angle(scene, p)))
    f_col = stability.Classification(
        state=np.where(found, stability.STATE_F, stability.STATE_NONE).astype(np.int32),
        metastable=f.metastable,
        min_eigenvalue=f.min_eigenvalue,
        kkt_multiplier=f.kkt_multiplier,
        stiffness=np.full_like(f.energy, np.nan),
        pinned=f.pinned,
        reason=f.reason,
        s0=np.ones_like(f.energy),
        energy=f.energy,
        converged=f.converged,
        iterations=np.full(f.energy.shape, suspended.N_NEWTON, np.int32),
        failure=np.where(f.converged, 0, stability.NOT_CONVERGED).astype(np.int32),
        outcome=np.asarray(results.outcome(stability.STATE_F, f.reason, interior), np.int32),
    )

    def put(col, a):
        a = np.array(a)
        a[..., -1] = col
        return a

    return jax.tree.map(put, f_col, cl)


def _analytic_block(scene, n_s0, replicated, batched):
    """Per-device block: analytic verdicts of the local w rows for every theta."""
    (theta,) = replicated
    w, D, omega, a = batched
    p = HairParams(theta=theta, w=w, D=D, omega=omega, a_over_dy=a)
    return analytic_verdict_grid(scene, p, n_s0=n_s0)


# ---------------------------------------------------------------- sharding over local devices

BATCH_AXIS = "batch"
_EXECUTABLES: dict = {}


def device_mesh(devices=None) -> jax.sharding.Mesh:
    """A 1-D :class:`jax.sharding.Mesh` (axis ``"batch"``) over ``devices``; by default every
    device this process can address (``jax.local_devices()``; all of ``jax.devices()`` in a
    single-process run)."""
    devices = jax.local_devices() if devices is None else list(devices)
    return jax.sharding.Mesh(np.asarray(devices), (BATCH_AXIS,))


def sharded_call(key, fn, device_mesh, replicated, batched):
    """Run ``fn(replicated, batched)`` with the leading (batch) axis of every leaf of
    ``batched`` split across ``device_mesh`` (a 1-D :class:`jax.sharding.Mesh` from
    :func:`device_mesh`); ``replicated`` goes to every device whole. The batch is padded to a
    multiple of the device count by repeating its last entry (the padding is computed and
    dropped). Each device runs ``fn`` on its own block (``jax.shard_map``), so a block function
    with a data-dependent loop (the minimiser's work queue) needs no communication between
    devices. ``device_mesh=None`` calls ``jax.jit(fn)`` on one device without sharding (the
    reference the sharded run is tested against). ``key`` names ``fn`` with all its static
    configuration (compiled executables are cached on it). Returns ``(outputs as numpy arrays,
    number of devices that held the output)``.
    """
    n_batch = jax.tree.leaves(batched)[0].shape[0]
    if device_mesh is None:
        cache_key = (key, None)
        if cache_key not in _EXECUTABLES:
            _EXECUTABLES[cache_key] = jax.jit(fn)
        out = _EXECUTABLES[cache_key](replicated, batched)
    else:
        n_dev = device_mesh.size
        n_pad = -(-n_batch // n_dev) * n_dev - n_batch
        batched = jax.tree.map(
            lambda a: np.concatenate([np.asarray(a), np.repeat(np.asarray(a)[-1:], n_pad, 0)]),
            batched,
        )
        cache_key = (key, tuple(d.id for d in device_mesh.devices.flat))
        if cache_key not in _EXECUTABLES:
            spec = jax.sharding.PartitionSpec
            _EXECUTABLES[cache_key] = jax.jit(
                jax.shard_map(
                    fn,
                    mesh=device_mesh,
                    in_specs=(spec(), spec(BATCH_AXIS)),
                    out_specs=spec(BATCH_AXIS),
                    check_vma=False,
                )
            )
        rep = jax.device_put(
            replicated, jax.sharding.NamedSharding(device_mesh, jax.sharding.PartitionSpec())
        )
        bat = jax.device_put(
            batched, jax.sharding.NamedSharding(device_mesh, jax.sharding.PartitionSpec(BATCH_AXIS))
        )
        out = _EXECUTABLES[cache_key](rep, bat)
    n_used = len(jax.tree.leaves(out)[0].sharding.device_set)
    return jax.tree.map(lambda a: np.asarray(a)[:n_batch], out), n_used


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


DISCRETE_PREFIX = "discrete_"
MANIFEST = "manifest.json"


class SweepData(dict):
    """The result of :func:`sweep`: a dict of ``(n_w, n_theta)`` numpy arrays, the analytic
    verdict's fields (:class:`AnalyticVerdict`) and, with ``discrete=True``, the discrete
    verdict's fields prefixed ``"discrete_"`` (:class:`jaxhair.stability.DiscreteVerdict`).
    ``info`` holds host-side facts about the run: ``n_devices`` (devices that held the last
    computed chunk's output), ``computed`` and ``loaded`` (chunk indices computed now / read
    back from ``out_dir``)."""

    info: dict


def _config(scene, theta, w, D, omega, a, discrete, n_segments, chunk, n_s0, options, starts):
    """JSON-able description of a sweep: chunks are only reused by a sweep with the same one."""
    return {
        "format": 1,
        "scene": {"state": scene.state, "tilted": scene.tilted, "three_d": scene.three_d},
        "theta": [float(x) for x in theta],
        "w": [float(x) for x in w],
        "D": float(D),
        "omega": float(omega),
        "a_over_dy": float(a),
        "discrete": bool(discrete),
        "n_segments": int(n_segments) if discrete else None,
        "options": repr(options) if discrete else None,
        "starts": [float(x) for x in starts] if discrete else None,
        "chunk": int(chunk),
        "n_s0": int(n_s0),
        "dtype": jnp.dtype(jnp.result_type(float)).name,
    }


def _keys(discrete):
    keys = list(AnalyticVerdict._fields)
    if discrete:
        keys += [DISCRETE_PREFIX + k for k in stability.DiscreteVerdict._fields]
    return keys


def _atomic_write(path: Path, write):
    """Write through a temporary file in the same directory and rename it: a reader (or a
    resumed sweep) sees either no file or a complete one, never a partial one."""
    # unique per process and host: processes of a multi-host sweep share the directory
    tmp = path.with_name(f".{path.name}.{socket.gethostname()}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _load_chunk(path: Path, n_rows, n_theta, keys):
    """A saved chunk's arrays, or None if the file is missing, unreadable or of the wrong
    layout (it is then recomputed)."""
    if not path.exists():
        return None
    try:
        with np.load(path) as saved:
            part = {k: saved[k] for k in keys}
    except Exception:  # corrupt or foreign file: recompute (a resumed sweep must not crash)
        return None
    if any(v.shape != (n_rows, n_theta) for v in part.values()):
        return None
    return part


def _prepare_dir(out_dir: Path, config, single_process):
    out_dir.mkdir(parents=True, exist_ok=True)
    if single_process:  # leftovers of an interrupted run (never read; removed for tidiness)
        for stale in out_dir.glob(".*.tmp"):
            stale.unlink(missing_ok=True)
    manifest = out_dir / MANIFEST
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
        except ValueError:
            old = None
        if old is not None and old != config:
            differ = sorted(k for k in config if old.get(k) != config[k])
            raise ValueError(
                f"{out_dir} holds chunks of a different sweep (differs in {', '.join(differ)}); "
                "remove it or choose another directory"
            )
        if old is not None:
            return
    _atomic_write(manifest, lambda f: f.write(json.dumps(config).encode()))


def _chunk_rows(c, chunk, n_w):
    return slice(c * chunk, min((c + 1) * chunk, n_w))


def _compute_chunk(cfg, device_mesh, theta, w_rows, dtype):
    """Analytic (and discrete) verdicts of one chunk of w rows, sharded over ``device_mesh``."""
    scene, chunk, n_s0 = cfg["scene"], cfg["chunk"], cfg["n_s0"]
    n = len(w_rows)
    w_pad = np.pad(w_rows, (0, chunk - n), mode="edge").astype(dtype)  # one compiled shape
    full = lambda x: np.full(chunk, x, dtype)  # noqa: E731
    rows = (w_pad, full(cfg["D"]), full(cfg["omega"]), full(cfg["a"]))
    verdict, n_used = sharded_call(
        ("analytic", scene, n_s0),
        partial(_analytic_block, scene, n_s0),
        device_mesh,
        (theta.astype(dtype),),
        rows,
    )
    part = {k: np.asarray(v)[:n] for k, v in verdict._asdict().items()}
    if cfg["discrete"]:
        n_theta = len(theta)
        grid = lambda a: np.repeat(a[:n], n_theta).astype(dtype)  # noqa: E731
        P = cfg["pressure"]
        p = HairParams(
            theta=np.tile(theta, n).astype(dtype),
            w=grid(w_pad),
            D=grid(rows[1]),
            omega=grid(rows[2]),
            a_over_dy=grid(rows[3]),
            pressure=grid(full(P)) if P != 0.0 else None,
        )
        sc = dataclasses.replace(scene, tilted=True, pressure=True) if P != 0.0 else scene
        dv, n_used = _discrete_verdicts(
            sc, cfg["mesh"], cfg["options"], cfg["starts"], cfg["end_tol"], device_mesh, p
        )
        for k, v in dv._asdict().items():
            part[DISCRETE_PREFIX + k] = np.asarray(v).reshape(n, n_theta)
    return part, n_used


def sweep(
    scene: Scene,
    theta,
    w,
    D=2.0,
    omega=0.0,
    a_over_dy=0.0,
    *,
    discrete: bool = False,
    n_segments: int = 32,
    options=None,
    starts=None,
    end_tol: float = 1e-8,
    pressure: float = 0.0,
    chunk: int = 16,
    out_dir=None,
    progress: bool = True,
    n_s0: int = 257,
    devices=None,
    shard: bool = True,
    process_index: int | None = None,
    process_count: int | None = None,
) -> SweepData | None:
    """Metastability verdicts on the grid ``theta`` (1D, rad) x ``w`` (1D): analytic
    (:func:`analytic_verdict_grid`) and, with ``discrete=True``, discrete beside it: the verdict
    of :func:`jaxhair.stability.discrete_verdict_grid` (minimiser on ``discrete.mesh(n_segments)``
    from the exact fixed-s0 shapes at each s0 in ``starts`` (default
    ``stability.DEFAULT_STARTS``) and from F, then Hessian, KKT and pinning tests; fields of
    :class:`jaxhair.stability.DiscreteVerdict`). D, omega [rad] and a_over_dy are scalars;
    ``options`` is a :class:`jaxhair.minimise.SolverOptions` (``hessian_check`` and ``end_tol``
    are set as stability does).

    ``pressure`` (P = p L / gamma, default 0; P1 scenes with ``discrete=True`` only): the
    discrete verdicts are those of the model under Laplace pressure (``Scene(pressure=True)``:
    arcs of radius 1/P, the -P x area term; mesh ``discrete.mesh(n_segments,
    n_lower=n_segments // 2)``, whose dry lower part carries the tip load), at every point from
    the same starts and the F configuration. The analytic fields stay the zero-pressure ones (the
    exact core has no pressure; its F lines under pressure are :mod:`jaxhair.laplace`).

    Work proceeds in chunks of ``chunk`` w rows (a progress bar on stderr counts them). Each
    chunk is sharded across ``devices`` (default: all local devices) by :func:`sharded_call`;
    ``shard=False`` runs unsharded on the default device. With ``out_dir`` every finished chunk
    is written atomically as ``chunk_XXXX.npz`` next to a ``manifest.json`` describing the
    sweep; a rerun with the same arguments reads the chunks that are there (unreadable ones are
    recomputed) and computes the rest, and a different sweep in the same directory is refused
    (``ValueError``).

    Multi-process (``jax.distributed``): process ``process_index`` of ``process_count``
    (defaults: ``jax.process_index()``, ``jax.process_count()``) computes the chunks ``c`` with
    ``c % process_count == process_index`` on its own local devices and writes them to the
    shared ``out_dir`` (required then); no communication between processes is needed.

    Returns a :class:`SweepData` of ``(n_w, n_theta)`` arrays when every chunk is done, and
    ``None`` when chunks of other processes are still missing (assemble with
    :func:`load_sweep` once all have finished).
    """
    theta = np.asarray(theta, float).ravel()
    w = np.asarray(w, float).ravel()
    if theta.size < 1 or w.size < 1:
        raise ValueError(
            f"grid size n_theta = {theta.size}, n_w = {w.size} is outside the allowed range "
            "[1, inf) each"
        )
    # every grid value and the scalars, with the ranges of make_params (host side, once)
    validate_params(scene, HairParams(theta, w, D, omega, a_over_dy))
    if discrete:
        check_segments(n_segments)
    pressure = float(pressure)
    if pressure != 0.0:
        if not discrete or scene.state != "P1":
            raise ValueError(
                f"pressure = {pressure:g} needs discrete=True and a P1 scene (the exact core has "
                "no pressure; the doublet is not modelled under pressure)"
            )
        validate_params(
            dataclasses.replace(scene, tilted=True, pressure=True),
            HairParams(theta[:1], w[:1], D, omega, a_over_dy, pressure),
        )
    chunk = int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk = {chunk} must be >= 1")
    options = default_options() if options is None else options
    options = dataclasses.replace(options, hessian_check="none", end_tol=float(end_tol))
    starts = stability.DEFAULT_STARTS if starts is None else tuple(float(x) for x in starts)
    pi = jax.process_index() if process_index is None else int(process_index)
    pc = jax.process_count() if process_count is None else int(process_count)
    if not 0 <= pi < pc:
        raise ValueError(f"process_index = {pi} must be in [0, process_count = {pc})")
    if pc > 1 and out_dir is None:
        raise ValueError("a multi-process sweep needs a shared out_dir for its chunks")
    config = _config(
        scene, theta, w, D, omega, a_over_dy, discrete, n_segments, chunk, n_s0, options, starts
    )
    if pressure != 0.0:  # (absent at P = 0, so that chunks of earlier sweeps stay readable)
        config["pressure"] = pressure
    if discrete:
        n_lower = int(n_segments) // 2 if pressure != 0.0 else 1
        rod_mesh = discrete_mod.mesh(int(n_segments), n_lower=n_lower)
    cfg = {
        "scene": scene,
        "chunk": chunk,
        "n_s0": int(n_s0),
        "D": float(D),
        "omega": float(omega),
        "a": float(a_over_dy),
        "discrete": bool(discrete),
        "mesh": rod_mesh if discrete else None,
        "pressure": pressure,
        "options": options,
        "starts": starts,
        "end_tol": float(end_tol),
    }
    out = None if out_dir is None else Path(out_dir)
    if out is not None:
        _prepare_dir(out, config, pc == 1)
    dev_mesh = device_mesh(devices) if shard else None
    dtype = np.dtype(jnp.result_type(float))
    keys = _keys(discrete)
    n_chunks = math.ceil(len(w) / chunk)
    mine = [c for c in range(n_chunks) if c % pc == pi]
    parts, info = {}, {"n_devices": None, "computed": [], "loaded": []}
    label = "analytic + discrete sweep" if discrete else "analytic sweep"
    with Progress(len(mine), label, enabled=progress) as bar:
        for c in mine:
            rows = _chunk_rows(c, chunk, len(w))
            n = rows.stop - rows.start
            path = None if out is None else out / f"chunk_{c:04d}.npz"
            part = None if path is None else _load_chunk(path, n, len(theta), keys)
            if part is None:
                part, info["n_devices"] = _compute_chunk(cfg, dev_mesh, theta, w[rows], dtype)
                if path is not None:
                    _atomic_write(path, lambda f, part=part: np.savez(f, **part))
                info["computed"].append(c)
            else:
                info["loaded"].append(c)
            parts[c] = part
            bar.update()
    if out is not None and pc > 1:
        for c in range(n_chunks):
            if c not in parts:
                rows = _chunk_rows(c, chunk, len(w))
                got = _load_chunk(
                    out / f"chunk_{c:04d}.npz", rows.stop - rows.start, len(theta), keys
                )
                if got is None:
                    return None
                parts[c] = got
    data = SweepData({k: np.concatenate([parts[c][k] for c in range(n_chunks)]) for k in keys})
    data.info = info
    return data


def load_sweep(out_dir) -> SweepData:
    """Assemble a finished sweep from the chunk files in ``out_dir`` (e.g. written by several
    processes). Raises ``FileNotFoundError`` naming the missing or unreadable chunks."""
    out = Path(out_dir)
    config = json.loads((out / MANIFEST).read_text())
    n_w, n_theta, chunk = len(config["w"]), len(config["theta"]), config["chunk"]
    keys = _keys(config["discrete"])
    parts, missing = [], []
    for c in range(math.ceil(n_w / chunk)):
        rows = _chunk_rows(c, chunk, n_w)
        part = _load_chunk(out / f"chunk_{c:04d}.npz", rows.stop - rows.start, n_theta, keys)
        if part is None:
            missing.append(c)
        parts.append(part)
    if missing:
        raise FileNotFoundError(f"{out}: chunks {missing} are missing or unreadable")
    data = SweepData({k: np.concatenate([p[k] for p in parts]) for k in keys})
    data.info = {"n_devices": None, "computed": [], "loaded": list(range(len(parts)))}
    return data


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
    **kwargs,
):
    """Analytic verdicts only: :func:`sweep` with ``discrete=False`` (same chunking, resume and
    sharding). Returns a dict of ``(n_w, n_theta)`` numpy arrays (the fields of
    :class:`AnalyticVerdict`)."""
    return sweep(
        scene,
        theta,
        w,
        D,
        omega,
        a_over_dy,
        chunk=chunk,
        out_dir=out_dir,
        progress=progress,
        n_s0=n_s0,
        **kwargs,
    )
