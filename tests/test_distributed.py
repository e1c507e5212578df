"""A multi-process sweep under a real ``jax.distributed`` run on one machine, with a crash.

Two Python processes join one ``jax.distributed`` job on CPU (process 0 hosts the coordination
service) and compute one discrete sweep (6 chunks of one w row each) into a shared directory:
each process its chunks ``c % 2 == process_index``. Process 1 is SIGKILLed after it has
written its first chunk (chunk 1) and while it is inside its second, then started again with
the same arguments. Checked:

- the killed process left only complete chunks: exactly chunks 0, 1, 2, 4 on disk, and
  process 0's ``sweep`` returned None (chunks of process 1 missing);
- the restarted process rejoined the job, read chunk 1 from disk instead of recomputing it
  (``info["loaded"]``; the file's inode and mtime are untouched: every chunk write replaces the
  file, so a rewrite would change the inode), computed chunks 3 and 5, and returned the whole
  grid;
- that grid and :func:`jaxhair.sweep.load_sweep` of the directory equal a one-process run of
  the same sweep (in the pytest process) bit for bit, in every field.

Why process 1, and why ``jax_enable_recoverability``: with jax 0.10.2's default settings the
coordination service treats a task that connects again with a new incarnation as a fatal
error of the whole job ("1 unexpectedly tried to connect with a different incarnation. It has
likely restarted."): it aborts process 0, and the restarted process waits in ``initialize``
until its timeout. With ``jax_enable_recoverability`` (in every process) the service lets a
task fail and rejoin. Killing process 0 instead would take the service down with it, and
process 1 terminates as soon as its heartbeat finds no coordinator, so the coordinator is the
one that stays up. Under recoverability the shutdown barrier at exit no longer holds process 0
until the others are done, and a process whose coordinator has gone terminates, so process 0
waits for a release file that the test writes once the restarted process has exited.

Cost: process 1 compiles every program from scratch in each of its lives, whatever the
persistent compilation cache holds: JAX writes that cache from process 0 only, and on CPU the
cache key includes the device assignment, so process 1's programs (on its device 2048) never
match process 0's (device 0). The one-process reference (device 0) does hit process 0's
entries, and runs while process 1 compiles again, on the core that is free then.

No cross-process collectives are needed (each process computes on its own local device only),
so none is configured: the CPU client's default works. The kill is deterministic: process 1's
first life runs its first chunk for real and then stalls in the second (a stand-in for a long
chunk), so the SIGKILL always lands after exactly one chunk of it is on disk, however fast the
chunks come out of a warm compilation cache.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

from jaxhair import sweep
from jaxhair.params import Scene

THETA_DEG = [60.0, 95.0, 105.0]
W = [0.6, 1.0, 1.6, 2.0, 2.4, 2.8]  # one row per chunk: six chunks, three per process
KW = dict(discrete=True, n_segments=8, starts=(0.5,), chunk=1, progress=False)
# Generous (a process compiles for 20-35 s, longer on a loaded machine), but a hung child must
# fail the test, never stall it.
TIMEOUT = 300.0

_CHILD = textwrap.dedent(
    """
    import json, os, sys, time
    import jax
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_enable_recoverability", True)  # see the test module docstring
    import numpy as np
    from jaxhair import runtime, sweep
    runtime.configure()  # before any computation: the XLA:CPU scheduler deadlock
    from jaxhair.params import Scene

    port, pid, out_dir, result, mode = sys.argv[1:6]
    theta, w, kw = json.loads(sys.argv[6])
    jax.distributed.initialize(
        coordinator_address=f"localhost:{port}",
        num_processes=2,
        process_id=int(pid),
        initialization_timeout=120,
    )
    assert (jax.process_index(), jax.process_count()) == (int(pid), 2)
    assert len(jax.devices()) == 2 * len(jax.local_devices()), jax.devices()
    if mode == "stall":
        compute, calls = sweep._compute_chunk, []

        def stalling(*args, **kwargs):
            calls.append(None)
            if len(calls) > 1:  # the first chunk is on disk: wait here for the SIGKILL
                time.sleep(600)
                raise SystemExit("stalled process was not killed")
            return compute(*args, **kwargs)

        sweep._compute_chunk = stalling
    kw["starts"] = tuple(kw["starts"])
    data = sweep.sweep(Scene("P1"), np.radians(theta), np.asarray(w), out_dir=out_dir, **kw)
    if data is not None:
        np.savez(result + ".npz", **data)
    with open(result + ".tmp", "w") as f:
        json.dump({"returned": data is not None, "info": getattr(data, "info", None)}, f)
    os.replace(result + ".tmp", result)
    if mode == "hold":  # keep the coordination service up until the test releases it
        deadline = time.monotonic() + 600
        while not os.path.exists(result + ".release"):
            if time.monotonic() > deadline:
                sys.exit("never released")
            time.sleep(0.05)
    """
)


def _free_port():
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


class _Children:
    """The child processes of one test: started with their output in files (a full pipe would
    block a child), and all killed at the end whatever happened."""

    def __init__(self, tmp: Path):
        self.tmp, self.procs = tmp, {}
        self.script = tmp / "child.py"
        self.script.write_text(_CHILD)
        self.out = tmp / "chunks"
        self.port = _free_port()
        # gRPC honours proxy variables, and a proxy on the way to localhost can hang
        # jax.distributed.initialize (its own warning says so): the children get none
        env = {k: v for k, v in os.environ.items() if "proxy" not in k.lower()}
        env["JAX_PLATFORMS"] = "cpu"
        env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
        env["PYTHONUNBUFFERED"] = "1"
        self.env = env

    def start(self, name, pid, mode):
        grid = json.dumps([THETA_DEG, W, KW])
        args = [str(self.port), str(pid), str(self.out), str(self.tmp / name), mode, grid]
        with open(self.tmp / f"{name}.log", "w") as log:
            self.procs[name] = subprocess.Popen(
                [sys.executable, str(self.script), *args],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self.env,
            )

    def log(self, name):
        return f"--- {name} ---\n" + (self.tmp / f"{name}.log").read_text()[-4000:]

    def logs(self):
        return "\n".join(self.log(name) for name in self.procs)

    def wait_for(self, what, ready, alive):
        """Poll until ``ready()``; fail (with the logs) if a process of ``alive`` exits first
        or the time is up."""
        deadline = time.monotonic() + TIMEOUT
        while not ready():
            for name in alive:
                assert self.procs[name].poll() is None, f"{name} exited\n{self.logs()}"
            assert time.monotonic() < deadline, f"timed out waiting for {what}\n{self.logs()}"
            time.sleep(0.05)

    def finish(self, name, alive=()):
        """Wait for ``name`` to exit successfully (failing early if one of ``alive`` dies) and
        return what it wrote."""
        proc = self.procs[name]
        self.wait_for(f"{name} to exit", lambda: proc.poll() is not None, alive)
        assert proc.returncode == 0, f"{name}: exit status {proc.returncode}\n{self.logs()}"
        return json.loads((self.tmp / name).read_text())

    def kill_all(self):
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=60)


def _stat(path):
    st = path.stat()
    return st.st_ino, st.st_mtime_ns, st.st_size


def test_killed_process_rejoins_and_the_grid_is_exact(tmp_path):
    children = _Children(tmp_path)
    out = children.out
    try:
        children.start("p0", 0, "hold")
        children.start("p1", 1, "stall")
        children.wait_for("process 1's first chunk", (out / "chunk_0001.npz").exists, ["p1"])
        children.procs["p1"].send_signal(signal.SIGKILL)
        assert children.procs["p1"].wait(timeout=60) == -signal.SIGKILL
        children.wait_for("process 0's sweep", (tmp_path / "p0").exists, ["p0"])
        p0 = json.loads((tmp_path / "p0").read_text())
        assert p0 == {"returned": False, "info": None}  # chunks 3 and 5 are missing
        names = sorted(p.name for p in out.iterdir())
        assert names == [f"chunk_000{c}.npz" for c in (0, 1, 2, 4)] + ["manifest.json"], names
        before = {name: _stat(out / name) for name in names}

        children.start("p1-again", 1, "run")
        # the one-process run, while process 1 compiles again (see the module docstring)
        reference = sweep.sweep(Scene("P1"), np.radians(THETA_DEG), np.asarray(W), **KW)
        again = children.finish("p1-again", alive=["p0"])
        (tmp_path / "p0.release").touch()
        children.finish("p0")
    finally:
        children.kill_all()
    assert again["returned"]
    assert again["info"]["loaded"] == [1] and again["info"]["computed"] == [3, 5]
    # same local device count as the one-process run (an inherited XLA_FLAGS may force several)
    assert again["info"]["n_devices"] == reference.info["n_devices"]
    assert {name: _stat(out / name) for name in before} == before  # nothing rewritten

    assert reference.info["computed"] == list(range(len(W)))
    with np.load(tmp_path / "p1-again.npz") as f:
        returned = {k: f[k] for k in f.files}
    assembled = sweep.load_sweep(out)
    for got in (returned, assembled):
        assert got.keys() == reference.keys()
        for k in reference:
            assert got[k].dtype == reference[k].dtype, k
            np.testing.assert_array_equal(got[k], reference[k], err_msg=k)
