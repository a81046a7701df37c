"""``python -m vehicle_sim --compile``: compiles (or, cached, loads) what a start loads, and
exits 0 with one line."""

from __future__ import annotations

import subprocess
import sys


def test_compile_ahead_exits_after_caching() -> None:
    done = subprocess.run([sys.executable, "-m", "vehicle_sim", "--compile"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("vehicle_sim: compiled code cached (")
    quiet = subprocess.run([sys.executable, "-m", "vehicle_sim", "--compile", "--quiet"],
                           capture_output=True, text=True, timeout=300)
    assert quiet.returncode == 0 and quiet.stdout == ""
