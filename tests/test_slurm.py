"""The cluster path through a real SLURM controller (issue 15): `python -m pytest -m slurm`.

Not in the default run (pyproject: addopts `-m "not slurm"`): it installs Debian's slurm-wlm and
munge if missing, starts munged, slurmctld and slurmd, runs the default target through
profiles/slurm and locally with -j2, and takes a few minutes. tests/slurm/run_slurm_check.py
does the work; this test runs it, skips with its reason where it cannot run (not root, no
apt-get, no network to Debian's packages), and checks that no daemon or job step it started is
left running whatever the outcome.
"""

import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
import time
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


def _skip(reason):
    """Skip, or fail under QRM_REQUIRE_SLURM=1 (set in .ci/run): there a skip would make CI
    green while the cluster path went unchecked."""
    if os.environ.get("QRM_REQUIRE_SLURM") == "1":
        pytest.fail(f"QRM_REQUIRE_SLURM=1 but the SLURM check cannot run: {reason}")
    pytest.skip(reason)


def test_default_target_through_slurm_is_byte_identical_to_local():
    if not sys.platform.startswith("linux"):
        _skip(f"the SLURM check needs Linux (this is {sys.platform})")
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
        _skip(f"SLURM check cannot run here: {reason[-1] if reason else out[-500:]}")
    failures = re.findall(r"^FAIL: .*", out, flags=re.M)
    assert proc.returncode == 0, "\n".join(failures) or out[-3000:]
    # every artefact: all outputs the default target declares, each compared
    passed = re.search(r"PASS: (\d+) artefacts .*; (\d+) of (\d+) declared outputs .* "
                       r"byte-identical", out, flags=re.S)
    assert passed, out[-3000:]
    n_files, n_seen, n_declared = (int(g) for g in passed.groups())
    assert n_seen == n_declared and n_files >= n_declared > 10, out[-3000:]


def _daemons_of(base):
    """PIDs whose command line names the check's work folder (munged, slurmctld, slurmd)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if str(base).encode() in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                pass
    return found


PARENT = r"""
import subprocess, sys
# a stand-in for pytest under CI: reads the check's stdout through a pipe, copies it to a file
proc = subprocess.Popen([sys.executable, sys.argv[1], "--marker", sys.argv[2]],
                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
with open(sys.argv[3], "w") as f:
    f.write(f"CHECK_PID {proc.pid}\n")
    for line in proc.stdout:
        f.write(line)
        f.flush()
"""


@pytest.mark.parametrize("how", ["sigterm_group_twice", "sigkill_check"])
def test_clean_up_survives_the_parent_killed_mid_run(tmp_path, how):
    """Issue 22, as a CI timeout does it: SIGTERM (twice) to the process group of a parent that
    reads the check's stdout through a pipe, while Snakemake runs on the cluster (the check's
    own clean-up must not stop at the dead pipe); or SIGKILL to the check itself (no clean-up
    of its own can run: its watchdog must do it). Nothing the check started may remain: no
    process with its marker (munged, slurmctld, slurmd, Snakemake, job steps), none naming
    its work folder."""
    if not sys.platform.startswith("linux"):
        _skip(f"the SLURM check needs Linux (this is {sys.platform})")
    marker = f"qrm-slurm-{uuid.uuid4().hex}"
    out = tmp_path / "out.txt"
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(SCRIPT), marker, str(out)],
                              stdin=subprocess.DEVNULL, start_new_session=True)
    base, t_end = None, time.monotonic() + 900
    try:
        while time.monotonic() < t_end and parent.poll() is None:
            text = out.read_text() if out.exists() else ""
            m = re.search(r"work folder (\S+);", text)
            base = m.group(1) if m else base
            if "--workflow-profile" in text:  # Snakemake runs on the cluster
                break
            time.sleep(1)
        text = out.read_text() if out.exists() else ""
        if parent.poll() is not None:
            reason = re.findall(r"^SKIP: (.*)$", text, flags=re.M)
            if reason:
                _skip(f"SLURM check cannot run here: {reason[-1]}")
            pytest.fail(f"the check ended before Snakemake ran:\n{text[-3000:]}")
        assert "--workflow-profile" in text, f"Snakemake did not start in 900 s:\n{text[-3000:]}"
        time.sleep(10)  # mid-run: jobs queued, the driver polling
        assert _check_module().marked_processes(marker), "nothing running mid-run?"
        if how == "sigkill_check":
            os.kill(int(re.search(r"^CHECK_PID (\d+)$", text, flags=re.M).group(1)),
                    signal.SIGKILL)
        for _ in range(2):
            os.killpg(parent.pid, signal.SIGTERM)
            time.sleep(0.5)
        parent.wait(timeout=30)
    finally:
        if parent.poll() is None:
            os.killpg(parent.pid, signal.SIGKILL)
    mod = _check_module()
    t_end = time.monotonic() + 120
    while time.monotonic() < t_end and (mod.marked_processes(marker) or _daemons_of(base)):
        time.sleep(1)
    left = mod.marked_processes(marker) + _daemons_of(base)
    assert not left, f"left running: {[mod.cmdline(p) for p in left]}"
    if base and Path(base).name.startswith("qrm-slurm-check-"):
        shutil.rmtree(base, ignore_errors=True)  # kept by an interrupted check, for inspection
