import subprocess
import sys
import tempfile

import numpy as np
import pytest

import cartpush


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
