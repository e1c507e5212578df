"""Figures of chain dynamics: final chains along the row (like the paper's Fig. 5) and a film of
one run (PNG frames and, where Pillow is present, a GIF). Lengths in L."""

from __future__ import annotations

import math
from pathlib import Path

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402  (Pillow: a dependency of matplotlib)

from jaxhair import dynamics as dy  # noqa: E402
from jaxhair import figures  # noqa: E402
from jaxhair.chain import fixed_mesh as ce  # noqa: E402
from jaxhair.params import HairParams  # noqa: E402

__all__ = ["chain_points", "draw_chain", "fig5", "plot_final_chains", "write_film"]

_HAIR_COLOURS = {
    "F": "tab:gray",
    "P1+": "black",
    "P1-": "tab:blue",
    "P2": "tab:purple",
    "U": "tab:red",
    "C": "tab:brown",
    "wall": "tab:orange",
}


def chain_points(state: ce.ChainState, flooded, omega, D):
    """Host arrays for drawing one chain: hair polylines (M, N + 1) x and z in the row frame,
    interface end points (M, 2, 2) of the dry gaps, and the flooded mask."""
    geo = ce.geometry(state.q, omega)
    m = state.a.shape[0]
    roots = D * np.arange(m)
    x = np.asarray(geo.x) + roots[:, None]
    z = np.asarray(geo.z)
    a, b = np.clip(np.asarray(state.a), 0, 1), np.clip(np.asarray(state.b), 0, 1)
    xa, za = (np.asarray(v) for v in ce.contact_points(geo, a))
    xb, zb = (np.asarray(v) for v in ce.contact_points(geo, np.roll(b, 1)))
    xb, zb = np.roll(xb, -1) + roots + D, np.roll(zb, -1)
    ends = np.stack([np.stack([xa + roots, za], -1), np.stack([xb, zb], -1)], 1)
    return x, z, ends, np.asarray(flooded)


def draw_chain(ax, state, flooded, omega, D, *, z0=0.0, labels=None, title=None):
    """Draw one chain at height offset ``z0``: flooded gaps filled with liquid (light blue),
    interfaces (blue), hairs coloured by their label (:data:`jaxhair.dynamics.HAIR_LABELS`)."""
    x, z, ends, fl = chain_points(state, flooded, omega, D)
    m = x.shape[0]
    for n in range(m):
        if fl[n]:
            # the gap between hair n and n + 1 (periodic: the last one wraps to hair 0 + M D)
            xr = x[(n + 1) % m] + (m * D if n + 1 == m else 0.0)
            px = np.concatenate([x[n], xr[::-1]])
            pz = np.concatenate([z[n], z[(n + 1) % m][::-1]]) + z0
            ax.fill(px, pz, color="lightblue", lw=0)
        else:
            ax.plot(ends[n, :, 0], ends[n, :, 1] + z0, color="tab:blue", lw=1.0)
    for n in range(m):
        colour = _HAIR_COLOURS.get(labels[n], "black") if labels is not None else "black"
        ax.plot(x[n], z[n] + z0, color=colour, lw=1.4)
    ax.plot([-0.5 * D, (m - 0.5) * D], [z0, z0], color="0.4", lw=0.8)
    if title:
        ax.text(-0.5 * D, z0 + 1.15, title, fontsize=7, va="bottom")


def plot_final_chains(flow: dy.Flow, params, result: dict, *, max_rows: int = 8, title=None):
    """Figure of the final chains of a batch (one row per seed, at most ``max_rows``) from a
    :func:`jaxhair.dynamics.summary` ``result``; returns the matplotlib figure."""
    runs = result["runs"][:max_rows]
    m = flow.flooded.shape[1]
    D = float(np.asarray(params.D).reshape(-1)[0])
    omega = float(np.asarray(params.omega).reshape(-1)[0])
    fig, ax = plt.subplots(figsize=(min(16, 1.0 + 0.32 * m * D), 0.4 + 1.8 * len(runs)))
    for i, r in enumerate(runs):
        st = jax.tree_util.tree_map(lambda v, i=i: v[i], flow.state)
        tag = (
            f"seed {r['seed']}: P1 {r['fraction_P1']:.2f}, U {r['fraction_U']:.2f}, "
            f"{r['domains']} domains, E/M = {r['energy_per_hair']:+.4f}"
        )
        draw_chain(
            ax, st, flow.flooded[i], omega, D, z0=-1.9 * i, labels=r["hair_states"], title=tag
        )
    ax.set_aspect("equal")
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=9)
    return fig


def write_film(frames, params, out_dir, *, member: int = 0, name: str = "film") -> list:
    """PNG frames ``name_NNN.png`` of batch member ``member`` from :func:`jaxhair.dynamics.relax`
    frames, and ``name.gif`` where Pillow is installed. Returns the written paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    D = float(np.asarray(params.D).reshape(-1)[0])
    omega = float(np.asarray(params.omega).reshape(-1)[0])
    paths, images = [], []
    for k, (t, fl) in enumerate(frames):
        st = jax.tree_util.tree_map(lambda v: v[member], fl.state)
        gaps = dy.gap_labels(st, fl.flooded[member])
        labels = [dy.HAIR_LABELS[c] for c in np.asarray(dy.hair_labels(gaps))]
        m = st.a.shape[0]
        fig, ax = plt.subplots(figsize=(min(16, 1.0 + 0.32 * m * D), 1.8))
        draw_chain(ax, st, fl.flooded[member], omega, D, labels=labels, title=f"t = {t:.3g} tau")
        ax.set_aspect("equal")
        ax.axis("off")
        path = out_dir / f"{name}_{k:03d}.png"
        fig.savefig(path, dpi=90, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
        images.append(path)
    pics = [Image.open(p).convert("RGB") for p in images]
    size = pics[0].size
    pics = [p.resize(size) for p in pics]
    gif = out_dir / f"{name}.gif"
    pics[0].save(gif, save_all=True, append_images=pics[1:], duration=400, loop=0)
    paths.append(gif)
    return paths


def fig5(
    out_dir,
    name: str,
    omega_deg: float,
    *,
    n_hairs: int = 32,
    n_seeds: int = 8,
    n_segments: int = 12,
    noise: float = 1e-3,
    progress: bool = False,
) -> dict:
    """The paper's Fig. 5 from this model: flows from F at theta = 90 deg, w = 0.98, D/L = 2
    on hairs tilted by ``omega_deg``, ``n_seeds`` seeds; writes ``name``.png/.npz/.json with
    :func:`jaxhair.figures.write_figure` and returns the :func:`jaxhair.dynamics.summary`."""
    p = HairParams(theta=math.pi / 2, w=0.98, D=2.0, omega=math.radians(omega_deg))
    seeds = list(range(n_seeds))
    flow = dy.simulate(
        p, n_hairs=n_hairs, seeds=seeds, n_segments=n_segments, noise=noise, progress=progress
    )
    out = dy.summary(flow, p, seeds)
    s = out["summary"]
    fig = plot_final_chains(
        flow,
        p,
        out,
        max_rows=n_seeds,
        title=(
            f"From F at theta = 90 deg, w = 0.98, D/L = 2, Omega = {omega_deg:g} deg: "
            f"uniform P1 in {s['fraction_uniform_P1']:.2f} of {n_seeds} runs, mean P1 "
            f"{s['mean_fraction_P1']:.2f}, U {s['mean_fraction_U']:.2f}"
        ),
    )
    data = {
        "q": np.asarray(flow.state.q),
        "a": np.asarray(flow.state.a),
        "b": np.asarray(flow.state.b),
        "flooded": np.asarray(flow.flooded),
    }
    params = {
        "theta_deg": 90.0,
        "w": 0.98,
        "D": 2.0,
        "omega_deg": omega_deg,
        "hairs": n_hairs,
        "segments": n_segments,
        "noise": noise,
        "seeds": seeds,
        "source": "jaxhair.dynamics gradient flow",
        "summary": s,
    }
    figures.write_figure(fig, out_dir, name, data, params)
    plt.close(fig)
    return out
