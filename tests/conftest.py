import faulthandler
import os
import shutil
import subprocess
import sys
import tempfile
import threading

import numpy as np
import pytest

import cartpush

# A test still running after this long is hung (the longest runs take a few minutes): the run
# stops with every thread's stack, Python's and the native one, instead of running into CI's limit.
HANG_LIMIT_S = float(os.environ.get("CARTPUSH_TEST_HANG_S", "900"))
HANG_EXIT_CODE = 70


def _report_hang(config, nodeid: str) -> None:
    capman = config.pluginmanager.getplugin("capturemanager")
    if capman is not None:
        capman.suspend_global_capture(in_=False)  # the report must reach the real stderr
    err = sys.stderr
    err.write(f"\n{nodeid} still running after {HANG_LIMIT_S:g} s: hung; the threads' stacks follow\n")
    err.flush()
    faulthandler.dump_traceback(file=err, all_threads=True)
    if shutil.which("gdb"):
        try:
            r = subprocess.run(["gdb", "-p", str(os.getpid()), "-batch", "-nx", "-ex", "thread apply all bt 30"],
                               capture_output=True, text=True, timeout=120)
            err.write(r.stdout)
        except subprocess.TimeoutExpired:
            err.write("gdb did not finish in 120 s\n")
    err.flush()
    os._exit(HANG_EXIT_CODE)


def pytest_collection_modifyitems(config, items):
    """The whole runs of the stack (marked slow) first, the short tests after them: on the
    parallel step's workers the long ones then start early and the short ones fill in the
    end, instead of one long test starting last on one core while the other idles. A stable
    sort: every xdist worker collects the same order."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    timer = threading.Timer(HANG_LIMIT_S, _report_hang, args=(item.config, item.nodeid))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


@pytest.fixture(scope="session")
def arm() -> cartpush.DualArm:
    return cartpush.load_robot()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def pgm_map(tmp_path):
    """Writes a map_server map (PGM + YAML, 0.1 m cells, origin 0) of grey values (rows top
    first, as in the image) and returns its YAML path."""

    def write(grey: np.ndarray, name: str = "map"):
        rows, cols = grey.shape
        (tmp_path / f"{name}.pgm").write_bytes(f"P5\n{cols} {rows}\n255\n".encode() + grey.astype(np.uint8).tobytes())
        y = tmp_path / f"{name}.yaml"
        y.write_text(f"image: {name}.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
        return y

    return write


def walled_room(rows: int, cols: int) -> np.ndarray:
    """Grey values of a free room with a one-cell wall round it."""
    cells = np.full((rows, cols), 254, dtype=np.uint8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 0
    return cells


@pytest.fixture
def room():
    return walled_room


@pytest.fixture
def cli():
    """Runs ``python -m cartpush ARGS`` in the temporary directory; the CompletedProcess."""

    def run(*args):
        return subprocess.run([sys.executable, "-m", "cartpush", *map(str, args)], capture_output=True, text=True,
                              cwd=tempfile.gettempdir())

    return run


@pytest.fixture
def profile_active():
    """Activates a profile (a name or a file) for one test and restores the one before it."""
    from cartpush.profile import activate, active, load_profile

    before = active()
    yield lambda name: activate(load_profile(name))
    activate(before)
