"""The cluster path through a real SLURM controller (issue 15): `python -m pytest -m slurm`.

Not in the default run (pyproject: addopts `-m "not slurm"`): it installs Debian's slurm-wlm and
munge if missing, starts munged, slurmctld and slurmd, runs the default target through
profiles/slurm and locally with -j2, and takes a few minutes. tests/slurm/run_slurm_check.py
does the work; this test runs it, skips with its reason where it cannot run (not root, no
apt-get, no network to Debian's packages), and checks that no daemon or job step it started is
left running whatever the outcome.
"""

import importlib.util
import re
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

pytestmark = pytest.mark.slurm

SCRIPT = Path(__file__).resolve().parent / "slurm" / "run_slurm_check.py"
SKIP = 77
TIMEOUT_S = 2400  # backstop only: the script bounds each of its own steps


def _check_module():
    """The script as a module, for its `marked_processes` (the same scan it uses itself)."""
    spec = importlib.util.spec_from_file_location("run_slurm_check", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_default_target_through_slurm_is_byte_identical_to_local():
    if not sys.platform.startswith("linux"):
        pytest.skip(f"the SLURM check needs Linux (this is {sys.platform})")
    marker = f"qrm-slurm-{uuid.uuid4().hex}"
    proc = subprocess.Popen(
        [sys.executable, str(SCRIPT), "--marker", marker],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        out, _ = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGTERM)  # the script stops its daemons on SIGTERM
        out, _ = proc.communicate(timeout=120)
        print(out)
        pytest.fail(f"the SLURM check took more than {TIMEOUT_S} s; stopped it")
    print(out)  # shown by -rA / on failure: wall times, what was compared

    left = _check_module().marked_processes(marker)
    assert not left, f"processes of the SLURM check still running: {left}"

    if proc.returncode == SKIP:
        reason = re.findall(r"^SKIP: (.*)$", out, flags=re.M)
        pytest.skip(f"SLURM check cannot run here: {reason[-1] if reason else out[-500:]}")
    failures = re.findall(r"^FAIL: .*", out, flags=re.M)
    assert proc.returncode == 0, "\n".join(failures) or out[-3000:]
    passed = re.search(r"PASS: (\d+) artefacts .* byte-identical", out)
    assert passed and int(passed.group(1)) > 10, out[-3000:]
