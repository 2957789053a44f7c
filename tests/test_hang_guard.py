"""The suite's hang guard (conftest.py): a hung test stops the run with the threads' stacks."""

import os
import shutil
import subprocess
import sys
from pathlib import Path


def test_a_hung_test_stops_the_run_with_every_threads_stack(tmp_path):
    shutil.copy(Path(__file__).with_name("conftest.py"), tmp_path / "conftest.py")
    (tmp_path / "test_hangs.py").write_text(
        "import threading, time\n"
        "def test_waits_forever():\n"
        "    threading.Thread(target=time.sleep, args=(60,), daemon=True, name='helper').start()\n"
        "    time.sleep(60)\n"
        "def test_never_reached():\n"
        "    pass\n")
    env = dict(os.environ, CARTPUSH_TEST_HANG_S="3")
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=240, cwd=tmp_path)
    assert r.returncode == 70, r.stdout + r.stderr
    assert "test_hangs.py::test_waits_forever still running after 3 s: hung; the threads' stacks follow" in r.stderr
    assert 'File "' in r.stderr and "test_hangs.py\", line 4 in test_waits_forever" in r.stderr
    if shutil.which("gdb"):
        assert "Thread " in r.stderr and "#0 " in r.stderr  # the native stacks
    assert "test_never_reached" not in r.stdout + r.stderr
