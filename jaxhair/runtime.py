"""Process-level JAX settings for jaxhair's command line, its test suite and long user sessions.

Nothing here runs on ``import jaxhair``: the library never changes JAX's global configuration by
itself. The ``jaxhair`` command and the test suite call :func:`configure` once at start-up; a
user's script may do the same.

- Persistent compilation cache. XLA compilation dominates a cold call of the exact core (tens of
  seconds for the elliptic functions' large graphs); JAX's on-disk cache makes a second process
  reuse the compiled programs. The directory is ``$JAXHAIR_CACHE_DIR`` if set, else
  ``$XDG_CACHE_HOME/jaxhair/xla`` (default ``~/.cache/jaxhair/xla``). ``JAXHAIR_CACHE_DIR=off``
  (or ``0``, ``none``, the empty string) disables it.
- Synchronous dispatch on CPU. With asynchronous CPU dispatch, XLA:CPU has been seen to wait for
  ever on a buffer whose computation never completes (jax-ml/jax#25861; in this project a
  clean-clone test run stopped with every worker thread idle). Dispatching synchronously removes
  that hang; see ``benchmarks/RESULTS.md`` for its measured cost.
- XLA:CPU's concurrency-optimized thunk scheduler off (``XLA_FLAGS`` gets
  ``--xla_cpu_enable_concurrency_optimized_scheduler=false`` unless it names that flag). With it
  on, the batched discrete classification under Laplace pressure (eigenvalues after while loops)
  deadlocked inside the executable, every thread idle: in 2 of 3 runs of a 14-sweep loop within
  the first two sweeps, and in 2 of 3 pytest runs; with it off, 0 of 14 (``benchmarks/
  TESTSUITE.md``). XLA reads ``XLA_FLAGS`` once, when the backend starts: call
  :func:`configure` before the first computation.
- XLA:CPU's fusion emitters, optionally off (``configure(fusion_emitters=False)`` adds
  ``--xla_cpu_use_fusion_emitters=false`` unless ``XLA_FLAGS`` names that flag; the default
  leaves XLA's choice). Whether that compiles faster depends on the program (cold cache, one
  process each; ``benchmarks/TESTSUITE.md``, tenth pass): the exact core's elliptic programs
  compile in about half the time (tests/test_analytic.py 230 -> 106 s of CPU,
  tests/test_design.py 475 -> 214 s), the minimiser's and the stored boundary programs take
  longer (tests/test_minimise.py's convergence test 44 -> 65 s of wall time, the CLI's
  boundaries 47 -> 62 s); the whole test suite, which sets it, takes ~20 % less. Run times
  show no consistent change (``benchmarks/bench_compile_flags.py``), and the arithmetic is the
  same (no fast-math either way).
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

__all__ = [
    "CACHE_ENV",
    "FUSION_FLAG",
    "SCHEDULER_FLAG",
    "cache_dir",
    "configure",
    "memory_map_count",
]

CACHE_ENV = "JAXHAIR_CACHE_DIR"
_OFF = {"", "0", "off", "none", "false", "no"}


def cache_dir() -> Path | None:
    """The compilation cache directory; None where ``$JAXHAIR_CACHE_DIR`` turns it off."""
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        return None if value.strip().lower() in _OFF else Path(value).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "jaxhair" / "xla"


SCHEDULER_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
FUSION_FLAG = "--xla_cpu_use_fusion_emitters=false"


def _add_flag(flag: str) -> None:
    """Append ``flag`` to ``XLA_FLAGS`` unless the flag's name is already there (the caller's
    setting wins)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if flag.split("=", 1)[0].lstrip("-") not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {flag}".strip()


def configure(
    *,
    compile_cache: bool = True,
    async_dispatch: bool = False,
    concurrent_scheduler: bool = False,
    fusion_emitters: bool = True,
) -> Path | None:
    """Apply jaxhair's process settings; returns the cache directory in use (None if off).

    ``compile_cache``: use the persistent compilation cache at :func:`cache_dir` (every program
    that took at least 0.5 s to compile is stored). ``async_dispatch``: leave JAX's asynchronous
    CPU dispatch on (False, the default, turns it off: see the module docstring).
    ``concurrent_scheduler``: leave XLA:CPU's concurrency-optimized scheduler on (False, the
    default, adds :data:`SCHEDULER_FLAG` to ``XLA_FLAGS`` unless that flag is already named
    there). ``fusion_emitters``: False adds :data:`FUSION_FLAG` the same way (XLA:CPU's fusion
    emitters off: the exact core compiles in half the time, the minimiser slower; the module
    docstring); True, the default, leaves XLA's choice. Call before the first computation;
    calling again is harmless.
    """
    if not concurrent_scheduler:
        _add_flag(SCHEDULER_FLAG)
    if not fusion_emitters:
        _add_flag(FUSION_FLAG)
    jax.config.update("jax_cpu_enable_async_dispatch", bool(async_dispatch))
    path = cache_dir() if compile_cache else None
    if path is not None:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError:
            path = None  # read-only home: run without the cache rather than fail
    if path is not None:
        jax.config.update("jax_compilation_cache_dir", str(path))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


def memory_map_count() -> int | None:
    """Number of memory mappings of this process (``/proc/self/maps``), None where unavailable.

    Every compiled XLA:CPU executable holds mappings until it is released; the kernel's
    ``vm.max_map_count`` (65530 by default) caps the total, and a process that compiles without
    releasing crashes inside XLA once it is reached. Long sessions can watch this number.
    """
    try:
        with open("/proc/self/maps", "rb") as f:
            return sum(1 for _ in f)
    except OSError:
        return None
