import subprocess
import sys
import tempfile

import cartpush


def run(*args, cwd=None):
    # Outside the source tree, so that the installed package (with its _core) is the one run.
    return subprocess.run(
        [sys.executable, "-m", "cartpush", *args], capture_output=True, text=True, cwd=cwd or tempfile.gettempdir()
    )


def test_version():
    out = run("--version")
    assert out.returncode == 0
    assert out.stdout.strip() == f"cartpush {cartpush.__version__}"


def test_help_lists_usage():
    out = run("--help")
    assert out.returncode == 0
    assert out.stdout.startswith("usage: cartpush")


def test_unknown_command_fails():
    out = run("fly")
    assert out.returncode == 2
    assert "invalid choice" in out.stderr
