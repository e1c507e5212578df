"""Stored programs: compiled entry points that a new process reuses without tracing them again.

JAX's persistent compilation cache (``jaxhair.runtime``) skips XLA compilation in a second
process, but not Python tracing and lowering, which for the exact core's elliptic functions take
several seconds per entry point. :func:`run_stored` therefore keeps each program as a serialized
``jax.export`` artefact (StableHLO) beside the compilation cache: a later process deserialises it
(milliseconds) and compiles it, which the persistent cache answers. Nothing is traced again.

A program is ``fun(*arrays) -> pytree of arrays`` (dicts, lists and tuples; no custom classes),
with everything static baked into ``fun`` and named by ``key``. The store's file name hashes the
key, the argument shapes and dtypes, the JAX version, the x64 flag, the backend and the source of
every jaxhair module, so an edited or upgraded package never runs a stale program. Where the
cache is off (``JAXHAIR_CACHE_DIR=off``) programs are only memoised in memory.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from pathlib import Path

import jax

from jaxhair.runtime import cache_dir

__all__ = ["compile_stored", "run_stored", "store_dir"]

_MEMORY: dict[str, object] = {}


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    return _digest_of(Path(__file__).resolve().parent)


def _digest_of(root: Path) -> str:
    """SHA-256 of every ``*.py`` under ``root``, subpackages included (jaxhair.chain's modules
    are in stored programs), with their relative paths: a stored program never outlives a
    change of the code it was traced from."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def store_dir() -> Path | None:
    """Directory of the stored programs (None where the cache is off)."""
    base = cache_dir()
    return None if base is None else base.parent / "programs"


def _spec(x) -> str:
    return f"{jax.numpy.shape(x)}:{jax.numpy.result_type(x)}"


def _file_key(key: str, args) -> str:
    leaves, treedef = jax.tree_util.tree_flatten(args)
    parts = [
        key,
        str(treedef),
        ",".join(_spec(x) for x in leaves),
        jax.__version__,
        str(jax.config.jax_enable_x64),
        jax.default_backend(),
        _source_digest(),
    ]
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:32]


def _load(path: Path):
    try:
        return jax.export.deserialize(bytearray(path.read_bytes()))
    except Exception:  # a truncated or foreign file: rebuild it rather than fail
        return None


def _save(path: Path, exported) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        with os.fdopen(fd, "wb") as f:
            f.write(exported.serialize())
        os.replace(tmp, path)  # atomic: concurrent processes never read a partial file
    except OSError:
        pass  # read-only store: the program still runs, it is just not kept


def _stored(key: str, fun, args):
    """The jitted call of the stored program for these argument shapes (memoised per process;
    its executable lives in JAX's own caches, which ``jax.clear_caches()`` releases)."""
    name = _file_key(key, args)
    call = _MEMORY.get(name)
    if call is None:
        folder = store_dir()
        path = None if folder is None else folder / f"{name}.jaxexport"
        exported = _load(path) if path is not None and path.exists() else None
        if exported is None:
            exported = jax.export.export(jax.jit(fun))(*args)
            if path is not None:
                _save(path, exported)
        call = _MEMORY[name] = jax.jit(exported.call)
    return call


def compile_stored(key: str, fun, *args) -> None:
    """Compile (or load from the persistent cache) the program that :func:`run_stored` runs for
    these argument shapes, without running it: e.g. in a second thread while something else
    runs (XLA compiles and loads executables without holding the GIL)."""
    _stored(key, fun, args).lower(*args).compile()


def run_stored(key: str, fun, *args):
    """``jax.jit(fun)(*args)``, through the program store.

    ``key`` must name ``fun`` together with every static choice baked into it (state, mesh size,
    options); shapes and dtypes of ``args`` are added to it here. Returns what ``fun`` returns.
    """
    return _stored(key, fun, args)(*args)
