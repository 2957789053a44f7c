"""Running a study's runs: each in its own process (``python -m cartpush ...``), on this
machine's cores or as tasks on a Ray cluster, resumable.

A run is done when ``DIR/runs/ID/run.json`` exists: written (atomically) once its process
has ended, with its status — ``done`` (the command wrote its metrics.json; exit 0, or 1 for a
run that did not do what was asked) or ``error`` (a refusal, a crash, a signal, the
``--run-timeout``), the error being the run's own last line on stderr. An interrupted sweep
(Ctrl-C) kills its runs and writes nothing for them, and a run whose Ray worker was lost has
no run.json either: a sweep started again runs exactly those.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path

from cartpush.report.files import write_json_atomic
from cartpush.study.spec import Run

# Each run is one process of its own; its numerical libraries get one thread, or N workers
# would start N x cores threads (OpenMP, BLAS) and oversubscribe the machine.
RUN_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
KILL_GRACE_S = 5.0  # SIGTERM, then SIGKILL after this


def run_dir(out: Path, run: Run) -> Path:
    return out / "runs" / run.run_id


def finished(out: Path, run: Run) -> dict | None:
    """The run's run.json if it has ended, else None."""
    path = run_dir(out, run) / "run.json"
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def run_metrics(out: Path, run: Run, record: dict) -> dict | None:
    """The metrics.json of a finished run (its `record`, run.json), None if it ended in an error."""
    path = run_dir(out, run) / "metrics.json"
    return json.loads(path.read_text()) if record["status"] == "done" and path.is_file() else None


def _stop(proc: subprocess.Popen) -> None:
    """The run's whole process group: SIGTERM, then SIGKILL."""
    for sig, wait_s in ((signal.SIGTERM, KILL_GRACE_S), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


class Processes:
    """The runs' processes alive now, so that Ctrl-C can stop every one of them."""

    def __init__(self):
        self._lock = threading.Lock()
        self._alive: set[subprocess.Popen] = set()
        self.stopping = False

    def run(self, argv: list[str], out: Path, timeout_s: float | None) -> dict:
        """`python -m cartpush ARGV --out OUT` to its end; its status as run.json has it."""
        out.mkdir(parents=True, exist_ok=True)
        err_path = out / "stderr.txt"
        t0 = time.monotonic()
        with open(err_path, "w") as err, self._lock:
            if self.stopping:
                return {"status": "interrupted"}
            proc = subprocess.Popen([sys.executable, "-m", "cartpush", *argv, "--out", str(out)],
                                    stdout=subprocess.DEVNULL, stderr=err, env={**os.environ, **RUN_ENV},
                                    cwd=tempfile.gettempdir(), start_new_session=True)
            self._alive.add(proc)
        try:
            rc = proc.wait(timeout_s)
            timed_out = False
        except subprocess.TimeoutExpired:
            _stop(proc)
            rc, timed_out = proc.returncode, True
        finally:
            with self._lock:
                self._alive.discard(proc)
        seconds = time.monotonic() - t0
        if self.stopping and not timed_out:
            return {"status": "interrupted"}
        lines = err_path.read_text(errors="replace").strip().splitlines()
        if timed_out:
            error = f"timed out after {timeout_s:g} s"
        elif rc < 0:
            error = f"killed by signal {signal.Signals(-rc).name}" + (f": {lines[-1]}" if lines else "")
        elif (out / "metrics.json").is_file() and rc in (0, 1):
            error = None
        else:
            error = lines[-1] if lines else f"exit status {rc} and no metrics.json"
        return {"status": "error" if error else "done", "returncode": rc, "error": error,
                "seconds": round(seconds, 3), "host": socket.gethostname()}

    def stop_all(self) -> None:
        with self._lock:
            self.stopping = True
            alive = list(self._alive)
        for proc in alive:
            _stop(proc)


def _record(folder: Path, run: Run, result: dict) -> dict:
    record = {"run_id": run.run_id, "command": run.command, "options": run.options, "labels": run.labels, **result}
    write_json_atomic(folder / "run.json", record)
    return record


def run_locally(jobs: list[tuple[Run, Path]], workers: int, timeout_s: float | None, progress) -> None:
    """Each run into its folder (its --out), `workers` processes at a time on this machine;
    `progress(record)` after each. Ctrl-C stops every run and re-raises KeyboardInterrupt."""
    procs = Processes()

    def one(run: Run, folder: Path) -> dict:
        return procs.run(run.argv(), folder, timeout_s)

    pool = ThreadPoolExecutor(max_workers=workers)
    pending = {pool.submit(one, run, folder): (run, folder) for run, folder in jobs}
    try:
        while pending:
            done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in done:
                run, folder = pending.pop(future)
                result = future.result()
                if result["status"] != "interrupted":
                    progress(_record(folder, run, result))
    except KeyboardInterrupt:
        procs.stop_all()
        for future in pending:
            future.cancel()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# ------------------------------------------------------------------------------ Ray
def _shipped(run: Run) -> dict[str, dict[str, bytes]]:
    """The run's input files as bytes, per option; a map brings the image its YAML names."""
    import yaml

    out = {}
    for name, file in run.files.items():
        path = Path(file)
        files = {path.name: path.read_bytes()}
        if name == "map":
            image = yaml.safe_load(files[path.name]).get("image")
            if isinstance(image, str) and not Path(image).is_absolute():
                files[image] = (path.parent / image).read_bytes()
        out[name] = files
    return out


def run_shipped(run: Run, inputs: dict[str, dict[str, bytes]], timeout_s: float | None) -> dict:
    """On a worker: the run with its shipped inputs in a folder of its own; its status and
    every file its --out holds, as bytes."""
    with tempfile.TemporaryDirectory(prefix="cartpush-run-") as tmp:
        files = {}
        for name, contents in inputs.items():
            folder = Path(tmp) / "inputs" / name
            for rel, data in contents.items():
                (folder / rel).parent.mkdir(parents=True, exist_ok=True)
                (folder / rel).write_bytes(data)
            files[name] = str(folder / Path(run.files[name]).name)
        out = Path(tmp) / "out"
        result = Processes().run(run.argv(files), out, timeout_s)
        result["outputs"] = {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()}
        return result


def run_on_ray(jobs: list[tuple[Run, Path]], address: str, timeout_s: float | None, progress) -> int:
    """Each run as a task on the Ray cluster at `address` (one CPU each), its files back into
    its folder; `progress(record)` after each. Returns how many runs were lost with their
    workers (no run.json: a sweep started again runs them). Ctrl-C cancels the tasks and
    re-raises KeyboardInterrupt."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray-address needs Ray: pip install 'cartpush[ray]'") from None
    ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(run_shipped)
        pending = {task.remote(run, _shipped(run), timeout_s): (run, folder) for run, folder in jobs}
        lost = 0
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
                for ref in done:
                    run, folder = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayError:  # the worker or its node died: not the run's doing
                        lost += 1
                        continue
                    if folder.exists():
                        shutil.rmtree(folder)
                    for rel, data in result.pop("outputs").items():
                        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
                        (folder / rel).write_bytes(data)
                    progress(_record(folder, run, result))
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        return lost
    finally:
        ray.shutdown()


def run_jobs(jobs: list[tuple[Run, Path]], workers: int | None, ray_address: str | None,
             timeout_s: float | None, progress) -> int:
    """Each run into its folder: on the Ray cluster at `ray_address`, else `workers`
    processes at a time here (default: all of this machine's cores). Returns how many runs
    were lost with their Ray workers."""
    if not jobs:
        return 0
    if ray_address is not None:
        return run_on_ray(jobs, ray_address, timeout_s, progress)
    run_locally(jobs, workers or os.cpu_count() or 1, timeout_s, progress)
    return 0
