"""Paper Fig. 5 from the chain dynamics: an interface placed in F at theta = 90 deg, w = 0.98,
D/L = 2 on a periodic row of 32 hairs relaxes by the overdamped flow of jaxhair.dynamics
(seeded noise in the start). Vertical hairs end in a random sequence of P1 and U regions, hairs
tilted by 5 deg in uniform P1+. Writes fig5a/fig5b (PNG + data) and a film of one vertical run.

Run: python examples/fig5_dynamics.py [--out DIR] [--seeds 8]
"""

import argparse
import math

import jax

jax.config.update("jax_enable_x64", True)

from jaxhair import dynamics as dy  # noqa: E402
from jaxhair import dynamics_plot, runtime  # noqa: E402
from jaxhair.params import HairParams  # noqa: E402

runtime.configure()
ap = argparse.ArgumentParser()
ap.add_argument("--out", default=".")
ap.add_argument("--seeds", type=int, default=8)
args = ap.parse_args()

for name, omega in (("fig5a", 0.0), ("fig5b", 5.0)):
    out = dynamics_plot.fig5(args.out, name, omega, n_seeds=args.seeds, progress=True)
    s = out["summary"]
    print(
        f"Omega = {omega:g} deg: uniform P1 in {s['fraction_uniform_P1']:.2f} of the runs, "
        f"mean fraction of hairs in P1 {s['mean_fraction_P1']:.2f}, in U "
        f"{s['mean_fraction_U']:.2f}"
    )
    for r in out["runs"][:2]:
        print("  seed", r["seed"], " ".join(r["gap_states"]))

# a film of the first vertical run: the frames of the output-time ladder
p = HairParams(theta=math.pi / 2, w=0.98, D=2.0, omega=0.0)
flow, frames = dy.simulate(p, n_hairs=32, seeds=[0], frames=True)
paths = dynamics_plot.write_film(frames, p, f"{args.out}/film_fig5a", name="fig5a")
print(f"film: {len(paths)} files in {args.out}/film_fig5a")
