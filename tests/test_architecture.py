"""The package's structure (docs/ARCHITECTURE.md), checked on the source with ``ast``: imports run
one way, down the layers; ``params`` imports nothing from jaxhair; the numerics never import the
drivers; no import inside a function except in the CLI (start-up time); ``__all__`` everywhere;
``__init__`` only re-exports. Static checks: no JAX computation, milliseconds."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "jaxhair"

# The layers of docs/ARCHITECTURE.md (reading order). A module may import only modules of a
# strictly lower layer. A new module must be given its layer here (and in the document).
LAYERS = {
    # 0: parameters, result codes and helpers with no physics
    "params": 0,
    "results": 0,
    "batching": 0,
    "precision": 0,
    "runtime": 0,
    "units": 0,
    # 1: special functions and scalar roots
    "elliptic": 1,
    "roots": 1,
    "programs": 1,
    "pressure": 1,  # arc and polygon geometry under a Laplace pressure (no jaxhair imports)
    # 2: closed forms of the paper; the upper elastica segment near m = 1
    "closed_forms": 2,
    "elastica": 2,
    "laplace": 2,  # exact F state under pressure (elliptic functions, roots)
    "apparent": 2,  # a large drop's apparent angle on a periodic state (generalised Cassie-Baxter)
    # 3: the exact core
    "analytic": 3,
    # its Newton fast path
    "fast_equilibria": 4,
    # 4: curves and verdicts from the exact core; the discrete model
    "boundaries": 4,
    "verdicts": 4,
    "discrete": 4,
    # 5: models built on both: the chain package (periodic cells and their Bloch stability; the
    # chain energy of the dynamics, chain.fixed_mesh: per-gap contacts, flooding)
    "chain": 5,
    "chain_energy": 6,  # the old import path of chain.fixed_mesh (a re-export)
    "hessian": 5,  # the discrete energy's exact Hessian by its structure, O(N) solves
    # 6: the minimiser
    "minimise": 6,
    "chain_newton": 6,  # block-structured Newton on chain energies
    "drop": 6,  # finite drops on a row: cap, energy, margins, Newton with the Hessian, protocols
    "newton": 7,  # Newton steps with the structured Hessian (shares minimise's results)
    # 7: stability, implicit derivatives, extrapolation
    "stability": 7,
    "implicit": 7,
    "extrapolate": 7,
    # the overdamped flow of the chain energy (diffrax)
    "dynamics": 7,
    # 8: the discrete F state (discrete, laplace, stability)
    "suspended": 8,
    # 9: drivers: sweeps (their F verdict under pressure is suspended's) and designs
    "sweep": 9,
    "design": 9,
    # 10: the drivers' one-point computations as stored programs
    "stored": 10,
    # 11-14: figures, the dynamics' figures and films, the paper's reproduction, the command line
    "figures": 11,
    "dynamics_plot": 12,
    "drop_plot": 12,  # figures of finite drops
    "reproduce": 13,
    "cli": 14,
    "__main__": 15,
}
DRIVERS = {
    "sweep",
    "design",
    "stored",
    "figures",
    "dynamics_plot",
    "drop_plot",
    "reproduce",
    "cli",
    "__main__",
}


def _modules():
    """Every source file but the package's own __init__ (a subpackage's files count as that
    subpackage's module, e.g. jaxhair/design/window.py as "design")."""
    return sorted(p for p in PKG.rglob("*.py") if p != PKG / "__init__.py")


def _name(path):
    rel = path.relative_to(PKG)
    return rel.parts[0] if len(rel.parts) > 1 else path.stem


def _tree(path):
    return ast.parse(path.read_text(), filename=str(path))


def _jaxhair_imports(tree):
    """(module imported, line, inside a function) for every import of a jaxhair module."""
    out = []

    def visit(node, in_func):
        for child in ast.iter_child_nodes(node):
            f = in_func or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                mod = child.module
                if mod == "jaxhair":
                    out.extend((a.name, child.lineno, f) for a in child.names if a.name in LAYERS)
                    if any(a.name not in LAYERS for a in child.names):
                        out.append(("jaxhair", child.lineno, f))
                elif mod.startswith("jaxhair."):
                    out.append((mod.split(".")[1], child.lineno, f))
            elif isinstance(child, ast.Import):
                for a in child.names:
                    if a.name == "jaxhair" or a.name.startswith("jaxhair."):
                        parts = a.name.split(".")
                        out.append((parts[1] if len(parts) > 1 else "jaxhair", child.lineno, f))
            visit(child, f)

    visit(tree, False)
    return out


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_every_module_has_a_layer(path):
    assert _name(path) in LAYERS, f"{path.name}: give it a layer in LAYERS and ARCHITECTURE.md"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_imports_point_down_the_layers(path):
    me = _name(path)
    for mod, line, _ in _jaxhair_imports(_tree(path)):
        if mod == me:
            continue  # within a subpackage (jaxhair.design.*)
        if mod == "jaxhair":
            # the package itself (for jaxhair.__version__): only the output layers may
            assert LAYERS[me] >= LAYERS["figures"], f"{path.name}:{line} imports jaxhair"
            continue
        assert LAYERS[mod] < LAYERS[me], (
            f"{path.name}:{line} imports {mod} (layer {LAYERS[mod]}) from layer {LAYERS[me]}"
        )


def test_params_imports_nothing_from_jaxhair():
    assert _jaxhair_imports(_tree(PKG / "params.py")) == []


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_numerics_never_import_drivers(path):
    if _name(path) in DRIVERS:
        return
    bad = [(m, ln) for m, ln, _ in _jaxhair_imports(_tree(path)) if m in DRIVERS]
    assert bad == [], f"{path.name} imports drivers {bad}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_no_import_inside_a_function_outside_the_cli(path):
    if _name(path) in ("cli", "__main__"):
        return  # the CLI imports on use, for start-up time
    tree = _tree(path)
    found = []
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    found.append(f"{path.name}:{node.lineno} in {fn.name}")
    assert found == []


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_every_module_declares_all_and_it_resolves(path):
    if path.stem == "__main__":
        return
    tree = _tree(path)
    decl = [
        n
        for n in tree.body
        if isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in n.targets)
    ]
    assert len(decl) == 1, f"{path.name} has no __all__"
    names = ast.literal_eval(decl[0].value)
    assert len(names) == len(set(names))
    defined = set()
    for n in tree.body:
        if isinstance(n, (ast.FunctionDef, ast.ClassDef)):
            defined.add(n.name)
        elif isinstance(n, ast.Assign):
            defined |= {t.id for t in n.targets if isinstance(t, ast.Name)}
        elif isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
            defined.add(n.target.id)
        elif isinstance(n, (ast.Import, ast.ImportFrom)):
            defined |= {(a.asname or a.name).split(".")[0] for a in n.names}
    assert set(names) <= defined, f"{path.name}: __all__ names {set(names) - defined}"


def test_init_only_reexports():
    tree = _tree(PKG / "__init__.py")
    for n in tree.body:
        if isinstance(n, (ast.Import, ast.ImportFrom)):
            continue
        if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant):
            continue  # the docstring
        names = [getattr(t, "id", None) for t in getattr(n, "targets", [])]
        if isinstance(n, ast.Assign) and names in (["__all__"], ["__version__"], ["_LAZY"]):
            continue
        if isinstance(n, ast.FunctionDef) and n.name == "__getattr__":
            continue  # the lazy re-export of jaxhair.dynamics (PEP 562), checked below
        raise AssertionError(f"__init__.py:{n.lineno}: not a re-export ({ast.dump(n)[:60]})")


def test_dynamics_is_loaded_lazily():
    """``import jaxhair`` does not import diffrax (start-up time); ``jaxhair.dynamics`` still
    resolves, as an attribute and in ``__all__``."""
    import subprocess
    import sys

    code = (
        "import sys, jaxhair; assert 'diffrax' not in sys.modules, 'diffrax imported'; "
        "assert jaxhair.dynamics.__name__ == 'jaxhair.dynamics'; assert 'diffrax' in sys.modules; "
        "assert 'dynamics' in jaxhair.__all__"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_public_api_and_old_paths_resolve():
    import jaxhair
    import jaxhair.params as pm

    for name in jaxhair.__all__:
        assert hasattr(jaxhair, name), name
    # names that moved keep their old import paths
    from jaxhair import analytic, closed_forms, stability, sweep, verdicts

    assert pm.check_doublet_clearance is analytic.check_doublet_clearance
    assert closed_forms.cassie_angle is pm.cassie_angle
    assert closed_forms.anti_cassie_angle is pm.anti_cassie_angle
    assert sweep.analytic_verdict_grid is verdicts.analytic_verdict_grid
    assert sweep.AnalyticVerdict is verdicts.AnalyticVerdict
    assert stability.analytic_verdict_grid is verdicts.analytic_verdict_grid
