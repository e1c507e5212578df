"""Test configuration.

- float64 (the library itself never flips this flag);
- jaxhair's process settings (`jaxhair.runtime.configure`): synchronous CPU dispatch, which
  removes the XLA:CPU hang seen with asynchronous dispatch (jax-ml/jax#25861), the persistent
  compilation cache (``$JAXHAIR_CACHE_DIR`` moves or disables it), and XLA:CPU's fusion
  emitters off (``fusion_emitters=False``; subprocesses inherit the flag): the exact core's
  programs compile in half the time, the minimiser's in ~1.5x, and the whole suite takes ~20 %
  less (clean clones on the same machine and day: pytest 1930 s without it, 1539 s with it;
  benchmarks/TESTSUITE.md, tenth pass);
- compiled programs released after every test module (`jax.clear_caches()`), so that the
  process's memory-map count stays far below the kernel's `vm.max_map_count` over the whole
  suite; programs needed again come back from the persistent cache;
- faulthandler dumps every thread's stack on a crash, and pytest-timeout (configured in
  pyproject.toml) fails a hung test with its stack instead of eating CI's time;
- XLA:CPU's LLVM backend at optimisation level 0 (``--xla_backend_optimization_level=0`` in
  ``XLA_FLAGS``, unless the caller names a level; subprocesses of the tests inherit it): the
  suite is compile-bound. Level 1 cut its CPU time by ~25 % against the default (measured on
  test_pressure.py + test_laplace.py: 127 -> 95 CPU s); level 0 cuts another 14-35 % (user CPU,
  cold cache, one test each: a design derivative 48 -> 31 s, second-order convergence 67 -> 58 s,
  the F chain's Gibbs margins 55 -> 36 s; benchmarks/TESTSUITE.md, eighth pass). It changes how
  XLA's generated code is optimised, not what it computes (IEEE arithmetic at every level, no
  fast-math); the library's own settings are untouched.
- OpenBLAS (behind numpy's and scipy's LAPACK, which jaxlib's CPU eigh, solves and
  factorisations call) on one thread (``OPENBLAS_NUM_THREADS=1`` unless the caller sets it;
  subprocesses inherit it): with two test workers on two cores its worker threads spin for
  cores that are busy, which made a 96 x 96 eigh take 88 ms instead of 1 ms (measured) and
  tests/test_drop.py 305 s instead of 206 s (cold cache, a benchmark beside it; one run each).
"""

import faulthandler
import gc
import os

# before numpy, scipy or jax load OpenBLAS (the module docstring): subprocesses inherit it
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0"
    ).strip()

import jax  # noqa: E402
import pytest  # noqa: E402

from jaxhair import runtime  # noqa: E402

jax.config.update("jax_enable_x64", True)
runtime.configure(fusion_emitters=False)
faulthandler.enable()


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    yield
    jax.clear_caches()
    gc.collect()
