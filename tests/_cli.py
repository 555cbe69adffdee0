"""Running the command line in a subprocess, as a user would."""

import subprocess
import sys


def run_cli(*args, timeout=300, cwd=None):
    return subprocess.run([sys.executable, "-m", "mobipush.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)
