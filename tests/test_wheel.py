"""The package as a built wheel, not the editable checkout: ``pip wheel`` builds it from the
source tree; pip installs it (without dependencies) into a fresh virtual environment that sees
the test environment's packages only through a ``.pth`` line (so jax & co. are not downloaded
again, and the editable install's import hook, which lives in a ``.pth`` file of the test
environment's site-packages, is not processed there); ``jaxhair --version`` and one
``jaxhair point ... --json`` run from it in a directory without the source tree. The package
must come from the wheel (its ``__file__`` is checked), with every module the source has."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import jaxhair

ROOT = Path(__file__).resolve().parent.parent


def test_wheel_installs_and_runs_outside_the_source_tree(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(dist), str(ROOT)],
        check=True, timeout=300,
    )  # fmt: skip
    (wheel,) = dist.glob("jaxhair-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    src = {p.relative_to(ROOT).as_posix() for p in (ROOT / "jaxhair").rglob("*.py")}
    assert src <= names, f"modules missing from the wheel: {sorted(src - names)}"
    assert any(n.endswith("entry_points.txt") for n in names)

    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)  # ensurepip: offline, from the interpreter's own wheel
    py = env_dir / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()  # fmt: skip
    # the test environment's packages (jax, numpy, ...), after the fresh env's own site-packages
    Path(site, "test_env.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [str(py), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)],
        check=True, timeout=300,
    )  # fmt: skip
    run_dir = tmp_path / "elsewhere"
    run_dir.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = subprocess.run(
        [str(py), "-c", "import jaxhair; print(jaxhair.__file__)"],
        cwd=run_dir, env=env, check=True, capture_output=True, text=True,
    ).stdout.strip()  # fmt: skip
    assert Path(where).is_relative_to(Path(site)), where
    cmd = [str(env_dir / "bin" / "jaxhair")]  # the console script pip wrote for the wheel
    version = subprocess.run(
        cmd + ["--version"], cwd=run_dir, env=env, check=True, capture_output=True, text=True
    ).stdout.strip()
    assert version == f"jaxhair {jaxhair.__version__}"
    out = subprocess.run(
        cmd + ["point", "--theta", "70", "--w", "1.5", "--D", "2", "--n", "8", "--json"],
        cwd=run_dir, env=env, check=True, capture_output=True, text=True, timeout=400,
    ).stdout  # fmt: skip
    res = json.loads(out)
    # the README's example point: a stable, pinned P1 at s0 ~ 0.054 (tests/test_cli.py checks
    # the numbers against the exact core; here that the installed wheel computes them)
    assert any(r["stable"] and r["pinned"] and abs(r["s0"] - 0.054) < 1e-3 for r in res["analytic"])
    assert res["discrete"]["state"] == "P1" and res["discrete"]["converged"]
