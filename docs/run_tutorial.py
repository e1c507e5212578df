"""Run a tutorial (a jupytext percent script, ``# %%`` cells) cell by cell in one namespace and
write it as a Markdown page: markdown cells as text, code cells as code blocks, each followed by
what it printed. Used by the docs build (docs/hooks.py) and by tests/test_docs.py.

Usage: python docs/run_tutorial.py SCRIPT.py PAGE.md

The script runs with its own directory as the working directory (its figures land beside the
page, under figures/). Exit status 1, with the traceback on stderr, if a cell raises.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import time
import traceback
from pathlib import Path


def cells(source: str):
    """(kind, text, first line) per cell; kind "markdown" or "code"; the first line (1-based) of
    the cell's text in the script, so that tracebacks point into the script."""
    out, kind, buf, start = [], None, [], 0
    for i, line in enumerate(source.splitlines(), start=1):
        if line.startswith("# %%"):
            if kind is not None:
                out.append((kind, "\n".join(buf), start))
            kind = "markdown" if "[markdown]" in line else "code"
            buf, start = [], i + 1
        elif kind is not None:
            buf.append(line)
    if kind is not None:
        out.append((kind, "\n".join(buf), start))
    return out


def markdown_text(text: str) -> str:
    lines = text.splitlines()
    return "\n".join(line[2:] if line.startswith("# ") else line.lstrip("#") for line in lines)


def run(script: Path, page: Path) -> int:
    script, page = script.resolve(), page.resolve()
    os.chdir(script.parent)
    namespace = {"__name__": "__main__", "__file__": str(script)}
    parts = [
        f"<!-- generated from {script.name} by docs/run_tutorial.py: edit the script, "
        "not this page -->"
    ]
    t0 = time.perf_counter()
    for kind, text, start in cells(script.read_text()):
        if kind == "markdown":
            parts.append(markdown_text(text.strip("\n")))
            continue
        parts.append("```python\n" + text.strip("\n") + "\n```")
        buf = io.StringIO()
        try:
            with contextlib.redirect_stdout(buf):
                exec(compile("\n" * (start - 1) + text, str(script), "exec"), namespace)
        except Exception:
            traceback.print_exc()
            return 1
        if buf.getvalue().strip():
            parts.append("```text\n" + buf.getvalue().rstrip("\n") + "\n```")
    wall = time.perf_counter() - t0
    parts.append(f"*This page ran end to end in {wall:.0f} s when the docs were built.*")
    page.write_text("\n\n".join(parts) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(run(Path(sys.argv[1]), Path(sys.argv[2])))
