"""The ``jaxhair`` command's contract: JSON outputs against the analytic core, one-line errors
with status 2 and nothing written, phase maps written with their data.

The command is called in-process (``cli.main([...])``) so that one process traces and compiles
each program once (module fixtures share one run's output between tests); one test runs the
installed ``jaxhair`` executable itself, on input it refuses before any computation (cheap).
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import analytic, cli, closed_forms, stored
from jaxhair.params import HairParams, Scene


def point_params(theta, w, D=2.0):
    """Scalar parameters built as the command builds them (same leaf types, so the compiled
    analytic.equilibria is shared with the command and with tests/test_sweep.py)."""
    return HairParams(*(jnp.asarray(float(x)) for x in (theta, w, D, 0.0, 0.0)))


# ---------------------------------------------------------------- bad input

BAD = [
    (["point", "--theta", "0", "--w", "1", "--json"], "--theta", "(0, 180)"),
    (["point", "--theta", "180", "--w", "1", "--json"], "--theta", "(0, 180)"),
    (["point", "--theta", "nan", "--w", "1"], "--theta", "(0, 180)"),
    (["point", "--theta", "90", "--w", "0", "--json"], "--w", "(0, inf)"),
    (["point", "--theta", "90", "--w", "-1"], "--w", "(0, inf)"),
    (["point", "--theta", "90", "--w", "1", "--D", "0"], "--D", "(0, inf)"),
    (["point", "--theta", "90", "--w", "1", "--n", "1"], "--n", "[2, 4096]"),
    (["point", "--state", "P3", "--theta", "90", "--w", "1"], "--state", "'P1', 'P2'"),
    (["point", "--state", "P2", "--theta", "90", "--w", "1", "--omega", "5"], "--omega", "P2"),
    (["boundaries", "--D", "-2", "--json"], "--D", "(0, inf)"),
    (["phase", "--grid", "10x", "--out", "{tmp}/p.png"], "--grid", "NTHETAxNW"),
    (["phase", "--grid", "0x5", "--out", "{tmp}/p.png"], "--grid", "[2, 2001]"),
    (["phase", "--grid", "ten", "--out", "{tmp}/p.png"], "--grid", "NTHETAxNW"),
    (["phase", "--D", "0", "--out", "{tmp}/p.png"], "--D", "(0, inf)"),
    (["phase", "--chunk", "0", "--out", "{tmp}/p.png"], "--chunk", "[1, 1000000]"),
    (
        ["phase", "--theta-min", "100", "--theta-max", "90", "--out", "{tmp}/p.png"],
        "--theta-max",
        "",
    ),
    (["shape", "--theta", "200", "--w", "1", "--out", "{tmp}/s.png"], "--theta", "(0, 180)"),
]


@pytest.mark.parametrize("argv, name, allowed", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(argv, name, allowed, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path / "out")) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert name in lines[0] and allowed in lines[0], lines[0]
    assert not (tmp_path / "out").exists()  # nothing written, not even the directory


def test_installed_command_exits_2_on_bad_input(tmp_path):
    """The installed console script (pyproject's ``jaxhair = "jaxhair.cli:main"``, beside the
    interpreter) turns main's status into the process's exit status: 2 and one line on stderr,
    nothing on stdout, nothing written. Refused before JAX computes anything, so it is cheap."""
    exe = Path(sys.executable).with_name("jaxhair")
    assert exe.exists(), f"the jaxhair command is not installed beside {sys.executable}"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    out = tmp_path / "out" / "s.png"
    argv = [str(exe), "shape", "--theta", "200", "--w", "1", "--out", str(out)]
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--theta" in lines[0] and "(0, 180)" in lines[0], proc.stderr
    assert proc.stdout == "" and not (tmp_path / "out").exists()


# ---------------------------------------------------------------- point

THETA_DEG, W, D = 70.0, 1.5, 2.0


@pytest.fixture(scope="module")
def point_json():
    import contextlib
    import io

    buf = io.StringIO()
    argv = ["point", "--theta", str(THETA_DEG), "--w", str(W), "--D", str(D), "--n", "16"]
    with contextlib.redirect_stdout(buf):
        assert cli.main(argv + ["--json"]) == 0
    return json.loads(buf.getvalue())


def test_point_json_keys(point_json):
    assert {"analytic", "discrete"} <= point_json.keys()
    assert len(point_json["analytic"]) >= 1
    for row in point_json["analytic"]:
        assert row.keys() == {
            "s0",
            "alpha_deg",
            "psi_tip_deg",
            "energy",
            "apparent_angle_deg",
            "apparent_in_range",
            "stable",
            "pinned",
        }
    keys = {"state", "s0", "energy", "apparent_angle_deg", "min_eigenvalue", "converged"}
    assert keys | {"iterations"} <= point_json["discrete"].keys()


def test_point_json_apparent_angle_is_the_large_drop_law(point_json):
    # every state block's apparent angle is arccos(-1 - E/D) of its own energy (1e-9 deg: the
    # JSON's float64 round trip), inside the range here (hydrophilic P1 minima, -D < E < 0)
    for block in [*point_json["analytic"], point_json["discrete"]]:
        c = -1.0 - block["energy"] / D
        assert block["apparent_in_range"] == (-1.0 <= c <= 1.0)
        if block["apparent_in_range"]:
            assert abs(block["apparent_angle_deg"] - math.degrees(math.acos(c))) < 1e-9
    dis = point_json["discrete"]
    assert dis["apparent_in_range"] and 90.0 < dis["apparent_angle_deg"] < 180.0


# theta_eq(s0) on one array shape for every check of this module (the point's equilibria and
# their +-h neighbours, the fold's dense scan): one compiled theta_eq
N_SCAN = 4001


def theta_eq_on(w, s0):
    """theta_eq of vertical P1 (D = 2) at the s0 values given, evaluated in one padded call."""
    s0 = np.asarray(s0, float)
    pad = np.full(N_SCAN, 0.5)
    pad[: s0.size] = s0
    return np.asarray(analytic.theta_eq(Scene("P1"), point_params(0.0, w, D), pad))[: s0.size]


def test_point_json_analytic_against_core(point_json):
    rows = point_json["analytic"]
    h = 1e-5
    s0 = np.array([r["s0"] for r in rows])
    teq = theta_eq_on(W, np.concatenate([s0, s0 + h, s0 - h])).reshape(3, -1)
    p = point_params(math.radians(THETA_DEG), W, D)
    energy = jax.vmap(lambda s: analytic.free_energy(Scene("P1"), p, s))(jnp.asarray(s0))
    for i, row in enumerate(rows):
        # an equilibrium: theta_eq(s0) = theta (root refined to ~1e-12 in s0; theta_eq's slope
        # is O(1) per unit s0, so 1e-9 rad is a loose bound)
        assert abs(teq[0, i] - math.radians(THETA_DEG)) < 1e-9
        assert abs(float(energy[i]) - row["energy"]) < 1e-10
        # stable iff d theta_eq / d s0 > 0 (eq. stabilityYoung), by a central difference
        assert row["stable"] == ((teq[1, i] - teq[2, i]) > 0)
        # Gibbs pinning (eq. depin), from the printed angles
        assert row["pinned"] == (row["alpha_deg"] - row["psi_tip_deg"] < THETA_DEG)
    # the README's example point: P1 at s0 ~ 0.054, stable and pinned
    assert any(r["stable"] and r["pinned"] and abs(r["s0"] - 0.054) < 1e-3 for r in rows)


def test_point_json_discrete_against_analytic(point_json):
    dis = point_json["discrete"]
    best = min(
        (r for r in point_json["analytic"] if r["stable"] and r["pinned"]),
        key=lambda r: r["energy"],
    )
    assert dis["state"] == "P1" and dis["converged"] and dis["iterations"] > 0
    # O(h^2) discretisation error; measured at N = 16: |ds0| = 2.0e-4, |dF| = 3.1e-4 (and
    # 4.6e-5, 7.3e-5 at N = 32, the h^2 ratio); 2e-3 leaves a margin of ~6
    assert abs(dis["s0"] - best["s0"]) < 2e-3
    assert abs(dis["energy"] - best["energy"]) < 2e-3
    assert dis["min_eigenvalue"] > 0 and dis["pinned"] and dis["metastable"]


# ---------------------------------------------------------------- boundaries


@pytest.fixture(scope="module")
def boundaries_json():
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert cli.main(["boundaries", "--state", "P1", "--D", "2", "--json"]) == 0
    return json.loads(buf.getvalue())


def test_boundaries_json_contract(boundaries_json):
    out = boundaries_json
    assert {"critical_point", "cusp", "curves"} <= out.keys()
    assert out["critical_point"].keys() == {"theta_deg", "w"} == out["cusp"].keys()
    # critical point (appendix): theta = 90 deg, w0 = sqrt(L/D); solved numerically by the
    # command, so 1e-6 (its root tolerance is far tighter)
    assert abs(out["critical_point"]["theta_deg"] - 90.0) < 1e-6
    assert abs(out["critical_point"]["w"] - math.sqrt(1.0 / D)) < 1e-6
    # cusp (eq. cusp): the depinning curve at s0 = 0 against the closed form
    theta_c, w_c = closed_forms.cusp(D)
    assert abs(out["cusp"]["theta_deg"] - math.degrees(float(theta_c))) < 1e-4
    assert abs(out["cusp"]["w"] - float(w_c)) < 1e-4
    assert {"P->F", "P1->C (depinning)", "P1->C (s0->0)", "F unstable"} <= out["curves"].keys()
    for name, pts in out["curves"].items():
        pts = np.asarray(pts)
        assert pts.ndim == 2 and pts.shape[1] == 2 and len(pts) >= 2, name
        assert np.all((pts[:, 0] > 0) & (pts[:, 0] < 180)) and np.all(pts[:, 1] >= 0), name


def test_boundaries_fold_is_the_maximum_of_theta_eq(boundaries_json):
    """A point of the P -> F curve against an independent dense scan of theta_eq(s0)."""
    pts = np.asarray(boundaries_json["curves"]["P->F"])
    theta_deg, w = pts[len(pts) // 2]
    teq = theta_eq_on(w, np.linspace(0.0, 1.0, N_SCAN))
    # the scan's maximum is within O(ds^2 theta'') ~ 1e-7 rad of the true one: 1e-4 deg
    assert abs(np.degrees(np.nanmax(teq)) - theta_deg) < 1e-4


# ---------------------------------------------------------------- phase


@pytest.fixture(scope="module")
def phase_run(tmp_path_factory):
    """One ``phase --discrete`` run (analytic map, discrete verdicts beside it, boundaries):
    the two phase tests below assert on its files. (They were two runs, one without
    --discrete on this grid and one with it on a 5x4 grid: each compiled its own sweep.)"""
    out = tmp_path_factory.mktemp("phase") / "maps" / "p1.png"
    argv = ["phase", "--grid", "5x7", "--chunk", "2", "--theta-min", "50", "--theta-max", "130"]
    assert cli.main(argv + ["--discrete", "--n", "16", "--out", str(out), "--quiet"]) == 0
    return out


def test_phase_writes_png_and_data(phase_run, point_json):
    out = phase_run
    assert sorted(p.name for p in out.parent.iterdir()) == ["p1.json", "p1.npz", "p1.png"]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["grid"] == [5, 7] and meta["state"] == "P1" and "jaxhair_version" in meta
    with np.load(out.with_suffix(".npz")) as f:
        theta_deg, w, pm = f["theta_deg"], f["w"], f["partial_metastable"]
        assert pm.shape == (7, 5) and f["s0"].shape == (7, 5)
        assert "curves/P->F" in f.files
    np.testing.assert_allclose(theta_deg, np.linspace(50, 130, 5))
    assert pm.any() and not pm.all()
    # every verdict against the root-solving analytic core (degrees -> radians done right):
    # analytic.equilibria in the stored program that `point` ran (jaxhair.stored; fixture
    # point_json; its rows are checked against theta_eq and free_energy above), not the sweep's
    # grid
    for i, j in np.ndindex(pm.shape):
        p = point_params(math.radians(theta_deg[j]), w[i])
        eq = stored.equilibria(Scene("P1"), p)
        assert pm[i, j] == bool(np.any(np.asarray(eq.stable & eq.pinned))), (i, j)


def test_phase_discrete_marks_disagreements(phase_run):
    out = phase_run
    with np.load(out.with_suffix(".npz")) as f:
        ana, dis = f["partial_metastable"], f["discrete_partial_metastable"]
        np.testing.assert_array_equal(f["disagree"], ana != dis)
        assert f["discrete_min_eigenvalue"].shape == (7, 5)
    assert json.loads(out.with_suffix(".json").read_text())["n_segments"] == 16


def test_phase_under_pressure_writes_the_f_line(phase_run, tmp_path):
    """`phase --pressure` writes its (zero-pressure) map with the F -> P line under pressure
    (jaxhair.laplace) beside it. The grid and chunks of ``phase_run``: its compiled sweep and
    boundaries serve this run. (Moved here from tests/test_pressure.py for that reason.)"""
    png = tmp_path / "ph.png"
    argv = ["phase", "--grid", "5x7", "--chunk", "2", "--theta-min", "50", "--theta-max", "130"]
    assert cli.main(argv + ["--pressure", "0.1", "--out", str(png), "--quiet"]) == 0
    meta = json.loads(png.with_suffix(".json").read_text())
    assert meta["pressure"] == 0.1
    with np.load(png.with_suffix(".npz")) as f:
        assert "curves/F->P_(tip_depinning)" in f.files
        # the map itself is the zero-pressure one: the same verdicts as phase_run's
        with np.load(phase_run.with_suffix(".npz")) as g:
            np.testing.assert_array_equal(f["partial_metastable"], g["partial_metastable"])


def test_boundaries_json_p2_has_no_cusp(capsys):
    assert cli.main(["boundaries", "--state", "P2", "--D", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "cusp" not in out and {"P->F", "P2->U", "U->C"} <= out["curves"].keys()


@pytest.mark.parametrize("command", sorted(cli._HELP))
def test_every_subcommand_help_says_what_it_computes_and_its_units(command, capsys):
    assert cli.main([command, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse rewraps the description
    assert " ".join(cli._HELP[command].split()) in text
    assert "Units: angles in degrees" in text


def test_version(capsys):
    assert cli.main(["--version"]) == 0
    import jaxhair

    assert capsys.readouterr().out.strip() == f"jaxhair {jaxhair.__version__}"
