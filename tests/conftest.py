"""Test configuration.

- float64 (the library itself never flips this flag);
- jaxhair's process settings (`jaxhair.runtime.configure`): synchronous CPU dispatch, which
  removes the XLA:CPU hang seen with asynchronous dispatch (jax-ml/jax#25861), and the
  persistent compilation cache (``$JAXHAIR_CACHE_DIR`` moves or disables it);
- compiled programs released after every test module (`jax.clear_caches()`), so that the
  process's memory-map count stays far below the kernel's `vm.max_map_count` over the whole
  suite; programs needed again come back from the persistent cache;
- faulthandler dumps every thread's stack on a crash, and pytest-timeout (configured in
  pyproject.toml) fails a hung test with its stack instead of eating CI's time.
"""

import faulthandler
import gc

import jax
import pytest

from jaxhair import runtime

jax.config.update("jax_enable_x64", True)
runtime.configure()
faulthandler.enable()


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    yield
    jax.clear_caches()
    gc.collect()
