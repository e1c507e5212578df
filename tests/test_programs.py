"""Stored programs (jaxhair.programs): same results as jit, kept on disk, never traced again."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import programs

# A child process runs the same program against the same store and prints how often the
# Python body was traced: 0 means it was loaded, not rebuilt.
_CHILD = textwrap.dedent(
    """
    import jax, jax.numpy as jnp
    jax.config.update("jax_enable_x64", True)
    from jaxhair import programs, runtime
    runtime.configure()
    traced = 0
    def f(x, y):
        global traced
        traced += 1
        return {"s": jnp.sin(x) * y, "n": (jnp.sum(x * x),)}
    out = programs.run_stored("test/sin", f, jnp.linspace(0.0, 1.0, 5), jnp.asarray(2.0))
    print(traced, float(out["n"][0]), float(out["s"][-1]))
    """
)


def _child(store):
    env = dict(os.environ, JAXHAIR_CACHE_DIR=str(store / "xla"))
    run = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    traced, n, s = run.stdout.split()
    return int(traced), float(n), float(s)


def test_stored_program_matches_jit_and_is_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("JAXHAIR_CACHE_DIR", str(tmp_path / "xla"))
    calls = []

    def f(x, y):
        calls.append(1)
        return {"s": jnp.sin(x) * y, "n": (jnp.sum(x * x),)}

    x, y = jnp.linspace(0.0, 1.0, 5), jnp.asarray(2.0)
    out = programs.run_stored("test/sin-inproc", f, x, y)
    ref = jax.jit(f)(x, y)
    np.testing.assert_array_equal(np.asarray(out["s"]), np.asarray(ref["s"]))
    np.testing.assert_array_equal(np.asarray(out["n"][0]), np.asarray(ref["n"][0]))
    assert len(list(programs.store_dir().glob("*.jaxexport"))) == 1
    n_calls = len(calls)
    programs.run_stored("test/sin-inproc", f, x + 1.0, y)  # new values, same shapes
    assert len(calls) == n_calls  # memoised: not traced again
    programs.run_stored("test/sin-inproc", f, jnp.linspace(0.0, 1.0, 6), y)  # a new shape
    assert len(list(programs.store_dir().glob("*.jaxexport"))) == 2


def test_a_new_process_loads_instead_of_tracing(tmp_path):
    first = _child(tmp_path)
    second = _child(tmp_path)
    assert first[0] >= 1 and second[0] == 0  # the second process never ran the Python body
    assert first[1:] == second[1:]
    assert abs(first[1] - sum(v * v for v in np.linspace(0.0, 1.0, 5))) < 1e-14


def test_a_damaged_file_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("JAXHAIR_CACHE_DIR", str(tmp_path / "xla"))
    programs._MEMORY.clear()
    f = lambda x: 3.0 * x  # noqa: E731
    programs.run_stored("test/damaged", f, jnp.ones(3))
    (path,) = programs.store_dir().glob("*.jaxexport")
    path.write_bytes(b"not a program")
    programs._MEMORY.clear()
    out = programs.run_stored("test/damaged", f, jnp.ones(3))
    np.testing.assert_array_equal(np.asarray(out), 3.0 * np.ones(3))
    assert path.read_bytes() != b"not a program"


def test_source_digest_covers_subpackages(tmp_path):
    # a stored program is keyed by the package's source: a change in a subpackage's module
    # (jaxhair.chain.cell is traced into stored programs) must change the key
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    before = programs._digest_of(tmp_path)
    (tmp_path / "sub" / "b.py").write_text("y = 3\n")
    assert programs._digest_of(tmp_path) != before
    # and the package's own digest reads its subpackages
    pkg = Path(programs.__file__).resolve().parent
    assert programs._source_digest() == programs._digest_of(pkg)
    assert (pkg / "chain" / "cell.py").is_file()
