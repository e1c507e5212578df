"""Sweeps: chunked, resumable driver (analytic and discrete verdicts) and sharding.

Compile time dominates: every test of one kind uses the same grid and chunk shapes so that the
compiled executables are shared (module-scoped fixtures).
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import analytic, sweep
from jaxhair.params import HairParams, Scene

THETA = np.radians(np.linspace(50.0, 130.0, 5))
W = np.linspace(0.4, 2.8, 7)  # 7 rows in chunks of 2: four chunks, the last one short
CHUNK = 2


def _same(a, b):
    """Every field of two sweeps equal (NaN == NaN)."""
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture(scope="module")
def reference():
    """The analytic sweep without chunk files."""
    return sweep.sweep_analytic(Scene("P1"), THETA, W, chunk=CHUNK, progress=False)


def test_chunked_sweep_against_root_solved_equilibria(reference):
    """Every grid point against the independent root search of the analytic core
    (analytic.equilibria: sign changes of theta_eq - theta refined by multisection)."""
    scene = Scene("P1")
    for i, w in enumerate(W):
        for j, theta in enumerate(THETA):
            # leaf types as the command builds them: one compiled equilibria for the suite
            p = HairParams(*(jnp.asarray(float(x)) for x in (theta, w, 2.0, 0.0, 0.0)))
            eq = analytic.equilibria(scene, p)
            good = np.asarray(eq.stable & eq.pinned)
            assert reference["partial_metastable"][i, j] == good.any(), (theta, w)
            assert reference["suspended_metastable"][i, j] == bool(eq.suspended_metastable)
            if good.any():
                # lowest-energy metastable s0; the grid interpolates linearly between 257 s0
                # nodes, an O(1/256^2) ~ 2e-5 error: 1e-3 allows for steep theta_eq(s0)
                best = np.argmin(np.where(good, np.asarray(eq.energy), np.inf))
                assert abs(float(eq.s0[best]) - reference["s0"][i, j]) < 1e-3
                assert abs(float(eq.energy[best]) - reference["energy"][i, j]) < 1e-3
    assert reference["partial_metastable"].any() and not reference["partial_metastable"].all()


def test_resume_after_lost_corrupt_and_stale_files(reference, tmp_path):
    first = sweep.sweep_analytic(Scene("P1"), THETA, W, chunk=CHUNK, out_dir=tmp_path)
    _same(first, reference)
    assert first.info["computed"] == [0, 1, 2, 3]
    (tmp_path / "chunk_0001.npz").unlink()  # lost
    (tmp_path / "chunk_0002.npz").write_bytes(b"PK\x03\x04 truncated")  # corrupt
    (tmp_path / ".chunk_0003.npz.host.123.tmp").write_bytes(b"partial")  # stale temporary
    again = sweep.sweep_analytic(Scene("P1"), THETA, W, chunk=CHUNK, out_dir=tmp_path)
    assert again.info["computed"] == [1, 2] and again.info["loaded"] == [0, 3]
    _same(again, reference)
    assert not list(tmp_path.glob(".*.tmp"))
    _same(sweep.load_sweep(tmp_path), reference)


def test_interrupted_sweep_leaves_complete_chunks_only(reference, tmp_path, monkeypatch):
    real = sweep._compute_chunk
    calls = []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt  # as if the user pressed Ctrl-C during chunk 2
        return real(*args, **kwargs)

    monkeypatch.setattr(sweep, "_compute_chunk", flaky)
    with pytest.raises(KeyboardInterrupt):
        sweep.sweep_analytic(Scene("P1"), THETA, W, chunk=CHUNK, out_dir=tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["chunk_0000.npz", "chunk_0001.npz", "manifest.json"]
    with pytest.raises(FileNotFoundError, match=r"\[2, 3\]"):
        sweep.load_sweep(tmp_path)
    monkeypatch.setattr(sweep, "_compute_chunk", real)
    resumed = sweep.sweep_analytic(Scene("P1"), THETA, W, chunk=CHUNK, out_dir=tmp_path)
    assert resumed.info["computed"] == [2, 3]
    _same(resumed, reference)


def test_directory_of_another_sweep_is_refused(tmp_path):
    sweep.sweep_analytic(Scene("P1"), THETA, W, chunk=CHUNK, out_dir=tmp_path, progress=False)
    with pytest.raises(ValueError, match="different sweep.*D"):
        sweep.sweep_analytic(Scene("P1"), THETA, W, D=3.0, chunk=CHUNK, out_dir=tmp_path)
    with pytest.raises(ValueError, match="different sweep.*theta"):
        sweep.sweep_analytic(Scene("P1"), THETA[::-1], W, chunk=CHUNK, out_dir=tmp_path)


def test_process_split_covers_the_grid(reference, tmp_path):
    """Two processes of a multi-host run (simulated here in one process) share the directory:
    each computes its own chunks; the last to finish (or load_sweep) assembles the grid."""
    kw = dict(chunk=CHUNK, out_dir=tmp_path, progress=False, process_count=2)
    assert sweep.sweep_analytic(Scene("P1"), THETA, W, process_index=0, **kw) is None
    second = sweep.sweep_analytic(Scene("P1"), THETA, W, process_index=1, **kw)
    assert second.info["computed"] == [1, 3]
    _same(second, reference)
    _same(sweep.load_sweep(tmp_path), reference)


# ---------------------------------------------------------------- discrete verdicts, sharding

# One subprocess with 2 forced host devices runs the discrete sweep sharded (with chunk files,
# then resumed after losing a chunk) and unsharded; its compile time is the cost of this part,
# so the grid is tiny. Every point is >= 1 deg and >= 0.05 in w from every analytic P1
# boundary (checked: the analytic verdict is uniform on +-1 deg x +-0.05 around each), so the
# discrete and analytic verdicts must agree at all of them.
_SHARDED = textwrap.dedent(
    """
    import os, sys, json
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"  # before importing jax
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    from jaxhair import runtime, sweep
    runtime.configure()  # synchronous CPU dispatch (the XLA:CPU hang) and the compile cache
    from jaxhair.params import Scene
    assert len(jax.devices()) == 2, jax.devices()
    theta = np.radians([60.0, 95.0, 105.0])
    w = np.array([0.6, 1.6, 2.4])  # chunks of 2 rows: the second (1 row) is padded
    kw = dict(discrete=True, n_segments=16, starts=(0.5,), chunk=2, progress=False)
    a = sweep.sweep(Scene("P1"), theta, w, out_dir=sys.argv[2], **kw)
    os.remove(os.path.join(sys.argv[2], "chunk_0001.npz"))
    r = sweep.sweep(Scene("P1"), theta, w, out_dir=sys.argv[2], **kw)
    b = sweep.sweep(Scene("P1"), theta, w, shard=False, **kw)
    out = {}
    for tag, d in (("sharded", a), ("resumed", r), ("plain", b)):
        out.update({tag + "/" + k: v for k, v in d.items()})
    np.savez(sys.argv[1], **out)
    info = {tag: d.info for tag, d in (("sharded", a), ("resumed", r), ("plain", b))}
    print(json.dumps(info))
    """
)


@pytest.fixture(scope="module")
def two_devices(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sharded")
    script = tmp / "sharded.py"
    script.write_text(_SHARDED)
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
    proc = subprocess.run(
        [sys.executable, str(script), str(tmp / "out.npz"), str(tmp / "chunks")],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    with np.load(tmp / "out.npz") as f:
        data = {k: f[k] for k in f.files}
    return info, data


def _part(data, tag):
    return {k.split("/", 1)[1]: v for k, v in data.items() if k.startswith(tag + "/")}


def test_sharded_equals_unsharded_on_two_host_devices(two_devices):
    info, data = two_devices
    assert info["sharded"]["n_devices"] == 2 and info["plain"]["n_devices"] == 1
    sharded, plain = _part(data, "sharded"), _part(data, "plain")
    assert "discrete_partial_metastable" in plain and plain.keys() == sharded.keys()
    for k in plain:
        a, b = sharded[k], plain[k]
        if a.dtype.kind != "f":  # verdicts, states, iteration counts, codes: identical
            np.testing.assert_array_equal(a, b, err_msg=k)
        elif k.startswith("discrete_"):
            # same iterates; XLA vectorises batches of another size differently, so the last
            # bits differ and L-BFGS stops elsewhere inside its tolerance: |grad| <= 1e-9 and
            # Hessian eigenvalues >= 1e-2 here bound the spread by ~1e-7 (measured 6e-11)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-7, err_msg=k)
        else:  # analytic: no iteration, rounding only (measured equal)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=k)


def test_sharded_discrete_sweep_resumes(two_devices):
    info, data = two_devices
    assert info["sharded"]["computed"] == [0, 1]
    assert info["resumed"]["computed"] == [1] and info["resumed"]["loaded"] == [0]
    sharded, resumed = _part(data, "sharded"), _part(data, "resumed")
    for k in sharded:
        np.testing.assert_array_equal(resumed[k], sharded[k], err_msg=k)


def test_discrete_verdict_beside_analytic(two_devices):
    from jaxhair import stability

    d = _part(two_devices[1], "plain")
    ana, dis = d["partial_metastable"], d["discrete_partial_metastable"]
    np.testing.assert_array_equal(dis, ana)  # every point is away from the boundaries
    np.testing.assert_array_equal(d["discrete_suspended_metastable"], d["suspended_metastable"])
    assert ana.any() and not ana.all()
    # O(h^2) discretisation error at N = 16 (measured |ds0| <= 4e-3 at N = 8, i.e. ~1e-3 at
    # N = 16); 1e-2 is still far below the distance between distinct equilibria
    np.testing.assert_allclose(d["discrete_s0"][ana], d["s0"][ana], atol=1e-2)
    np.testing.assert_allclose(d["discrete_energy"][ana], d["energy"][ana], atol=1e-2)
    assert np.all(d["discrete_min_eigenvalue"][ana] > 0)
    assert np.all(d["discrete_state"][ana] == stability.STATE_P1)
    assert np.all(d["discrete_reason"][ana] == stability.INTERIOR)


def test_sharded_call_pads_to_device_multiple():
    """One device: padding is a no-op and the output comes back whole and in order."""
    mesh = sweep.device_mesh()
    x = np.arange(5.0)
    out, n_dev = sweep.sharded_call(("square",), lambda r, b: b * b, mesh, (), x)
    np.testing.assert_array_equal(out, x * x)
    assert n_dev == 1
