"""MkDocs hooks of the jaxhair site (mkdocs.yml ``hooks:``).

Before every build: (1) the tutorials (docs/tutorials/*.py, jupytext percent scripts) are run
end to end by docs/run_tutorial.py, each in its own process, and written as pages with their
printed output and figures; a tutorial that fails fails the build. ``JAXHAIR_DOCS_EXECUTE``:
``1`` runs every tutorial (what tests/test_docs.py does), ``0`` reuses the pages already
generated, unset (the default) runs a tutorial only where its page is missing or older than its
script, so that a rebuild after editing prose takes seconds. (2) The benchmark records
(benchmarks/*.md and the figures they show) are copied under docs/benchmarks/, so the
Performance pages are the records themselves, not copies that drift.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def _tutorials():
    for script in sorted((DOCS / "tutorials").glob("*.py")):
        page = script.with_suffix(".md")
        mode = os.environ.get("JAXHAIR_DOCS_EXECUTE", "auto")
        current = page.exists() and page.stat().st_mtime >= script.stat().st_mtime
        if page.exists() and (mode == "0" or (mode != "1" and current)):
            continue
        res = subprocess.run(
            [sys.executable, str(DOCS / "run_tutorial.py"), str(script), str(page)],
            capture_output=True,
            text=True,
            timeout=900,
        )
        if res.returncode != 0:
            raise RuntimeError(f"tutorial {script.name} failed:\n{res.stderr[-4000:]}")


def _benchmarks():
    dest = DOCS / "benchmarks"
    dest.mkdir(exist_ok=True)
    for src in sorted((ROOT / "benchmarks").iterdir()):
        if src.suffix in (".md", ".png"):
            shutil.copy2(src, dest / src.name)


def on_pre_build(config, **kwargs):
    _benchmarks()
    _tutorials()
