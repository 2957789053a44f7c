"""A command's output directory, written all at once: the run writes into a hidden staging
directory inside ``--out``; only a run that finishes moves its files in (``metrics.json``
last) and removes the files an earlier run left there, so the directory never mixes two runs
and never holds a partial one. An interrupted or failed run leaves the directory as it was."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

#: The list of the files the last finished run wrote (so that the next one can remove them).
MANIFEST = ".cartpush-files"


def check_writable(out: Path) -> None:
    """Raises ValueError (one line) unless ``out`` is, or can be made, a writable directory."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    existing = out
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"--out {out}: {existing} is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"--out {out}: {existing} is not writable")
    try:  # the permission bits do not say it all (root in /proc, a read-only mount): try
        os.rmdir(tempfile.mkdtemp(prefix=".cartpush-probe-", dir=existing))
    except OSError as err:
        raise ValueError(f"--out {out}: cannot create a directory in {existing}: {err.strerror}") from None


def _remove_earlier_run(out: Path, keep: set[str]) -> None:
    manifest = out / MANIFEST
    names = manifest.read_text().split("\n") if manifest.is_file() else []
    names.append("metrics.json")
    for name in names:
        # names of files directly in out only: a manifest never sends us elsewhere
        if name and name not in keep and "/" not in name and name not in (".", ".."):
            (out / name).unlink(missing_ok=True)


@contextlib.contextmanager
def staged(out: Path):
    """Yields the staging directory; on a clean exit its files replace the earlier run's."""
    created = []
    missing = out
    while not missing.exists():
        created.append(missing)
        missing = missing.parent
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".cartpush-partial-", dir=out))
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        for d in created:  # leave no directory a failed run made
            with contextlib.suppress(OSError):
                d.rmdir()
        raise
    files = sorted(p.name for p in stage.iterdir() if p.is_file())
    _remove_earlier_run(out, set(files))
    for name in files:
        if name != "metrics.json":
            os.replace(stage / name, out / name)
    (out / MANIFEST).write_text("\n".join(files) + "\n")
    if "metrics.json" in files:
        os.replace(stage / "metrics.json", out / "metrics.json")
    shutil.rmtree(stage, ignore_errors=True)
