"""The warm start of script jobs (qrmuscle.io.warm, issue 23): a job handed to the server runs
in a fork of it, with the client's descriptors, directory, arguments and exit status; a job the
server must not run (another environment, another library) runs cold in its client; a killed
client's child is killed; every job is accounted.  The byte identity of a warm run with a cold
one is tests/test_trust.py's (the cold -j1 against the warm -j2 run)."""

from __future__ import annotations

import ast
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qrmuscle.io import warm

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = REPO / "workflow" / "scripts"

# A stand-in for a Snakemake script job: the object hand_over reads, then what the job does.
JOB = '''
import types
snakemake = types.SimpleNamespace(rule="test_rule", wildcards={"muscle": "m"})
from qrmuscle.io.warm import hand_over
hand_over(globals())
import json, os, sys, time
import qrmuscle.io.warm as w
out = sys.argv[1]
what = sys.argv[2]
print("hello from the job", flush=True)
print("and its stderr", file=sys.stderr, flush=True)
info = {"pid": os.getpid(), "ppid": os.getppid(), "in_child": w._IN_CHILD, "argv": sys.argv,
        "cwd": os.getcwd(), "pandas_loaded": "pandas" in sys.modules}
with open(out, "w") as f:
    json.dump(info, f)
if what == "burn":
    t = time.process_time()
    while time.process_time() - t < 0.3:
        pass
elif what == "exit3":
    raise SystemExit(3)
elif what == "raise":
    raise RuntimeError("the job failed on purpose")
elif what == "sleep":
    time.sleep(60)
'''


def _wait_for(predicate, timeout_s):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def _alive(pid: int) -> bool:
    """Running (not gone, not a zombie)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A server as start_server makes it, parented by this test process; yields (env of its
    jobs, its pid, jobs.tsv)."""
    if warm.usable():
        pytest.skip(f"no warm start here: {warm.usable()}")
    d = tmp_path_factory.mktemp("warm")
    sock = str(Path(os.path.realpath("/tmp")) / f"qrmw-test-{os.getpid()}")
    jobs = d / "jobs.tsv"
    jobs.write_text(warm.JOBS_HEADER)
    env = dict(os.environ)
    env.pop(warm.DISABLE_VAR, None)
    env.update({warm.SOCKET_VAR: sock, warm.JOBS_VAR: str(jobs), warm.RUN_VAR: "test-run"})
    env = warm.server_env(env)
    log = open(d / "server.log", "w")
    proc = subprocess.Popen([sys.executable, "-c", "from qrmuscle.io.warm import main; main()",
                             sock, str(os.getpid())], env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    assert _wait_for(lambda: os.path.exists(sock), 60), (d / "server.log").read_text()
    yield env, proc.pid, jobs
    warm.stop_server(proc)
    log.close()
    assert not os.path.exists(sock)  # the server removes its socket when it stops


def _job(tmp_path, env, what, shell_exe=None, **kw):
    """Run JOB as a client; with ``shell_exe`` through that shell, as Snakemake runs a job."""
    script = tmp_path / "job.py"
    script.write_text(JOB)
    out = tmp_path / "info.json"
    cmd = [sys.executable, str(script), str(out), what]
    if shell_exe:
        cmd = [shell_exe, "-c", shlex.join(cmd)]
    r = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60,
                       **kw)
    info = json.loads(out.read_text()) if out.exists() else None
    return r, info


def test_a_handed_over_job_runs_in_a_fork_of_the_server_with_the_clients_io(server, tmp_path):
    env, server_pid, _ = server
    r, info = _job(tmp_path, env, "ok")
    assert r.returncode == 0, r.stderr
    assert info["ppid"] == server_pid and info["in_child"]  # the server's child ran it
    assert info["pandas_loaded"]  # ... with the stack already imported
    assert "hello from the job" in r.stdout and "and its stderr" in r.stderr
    assert info["cwd"] == str(tmp_path) and info["argv"][1:] == [str(tmp_path / "info.json"),
                                                                   "ok"]


@pytest.mark.parametrize("what, code, text", [("exit3", 3, ""),
                                              ("raise", 1, "the job failed on purpose")])
def test_the_client_exits_with_the_childs_status(server, tmp_path, what, code, text):
    env, server_pid, _ = server
    r, info = _job(tmp_path, env, what)
    assert info["ppid"] == server_pid
    assert r.returncode == code
    assert text in r.stderr
    if what == "raise":
        assert "Traceback" in r.stderr


def test_a_job_in_another_environment_runs_cold_and_says_why(server, tmp_path):
    env, server_pid, jobs = server
    r, info = _job(tmp_path, {**env, "SOME_SETTING": "x"}, "ok")
    assert r.returncode == 0
    assert "environment differs from the server's in SOME_SETTING" in r.stderr
    assert info["ppid"] == os.getpid() and not info["in_child"]  # the client ran it itself
    cold = [row for row in warm.read_jobs(jobs) if row["kind"] == "cold"]
    assert cold and cold[-1]["rule"] == "test_rule" and cold[-1]["wildcards"] == "muscle=m"


def test_every_job_is_accounted_with_its_childs_cpu(server, tmp_path):
    env, _, jobs = server
    before = len(warm.read_jobs(jobs))
    r, info = _job(tmp_path, env, "burn")
    assert r.returncode == 0
    rows = warm.read_jobs(jobs)[before:]
    assert [row["kind"] for row in rows] == ["job"]
    assert rows[0]["child_cpu_s"] >= 0.29  # the 0.3 s the job burnt, measured by wait4
    assert rows[0]["run"] == "test-run" and rows[0]["wall_s"] >= rows[0]["child_cpu_s"] - 0.05


def test_a_killed_client_has_its_child_killed(server, tmp_path):
    env, server_pid, _ = server
    script = tmp_path / "job.py"
    script.write_text(JOB)
    out = tmp_path / "info.json"
    client = subprocess.Popen([sys.executable, str(script), str(out), "sleep"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert _wait_for(out.exists, 30)
    time.sleep(0.05)
    child = json.loads(out.read_text())["pid"]
    assert _alive(child) and child != client.pid
    client.send_signal(signal.SIGKILL)  # as a cancelled job, or a killed Snakemake
    client.wait()
    assert _wait_for(lambda: not _alive(child), 3.0)  # SIGTERM on the client's EOF
    assert _alive(server_pid)  # the server goes on


def test_the_server_stops_with_its_snakemake(tmp_path):
    """A server whose parent died (a Snakemake killed with SIGKILL) kills its children,
    removes its socket and exits."""
    if warm.usable():
        pytest.skip(warm.usable())
    sock = str(Path(os.path.realpath("/tmp")) / f"qrmw-orphan-{os.getpid()}")
    env = dict(os.environ)
    env.pop(warm.DISABLE_VAR, None)
    env.update({warm.SOCKET_VAR: sock})
    env.pop(warm.JOBS_VAR, None)
    env = warm.server_env(env)
    parent = subprocess.Popen(
        [sys.executable, "-c",
         "import os, subprocess, sys, time\n"
         "p = subprocess.Popen([sys.executable, '-c', "
         "'from qrmuscle.io.warm import main; main()', sys.argv[1], str(os.getpid())],"
         " start_new_session=True)\n"
         "print(p.pid, flush=True)\n"
         "time.sleep(120)\n", sock],
        env=env, stdout=subprocess.PIPE, text=True)
    server_pid = int(parent.stdout.readline())
    assert _wait_for(lambda: os.path.exists(sock), 60)
    script = tmp_path / "job.py"
    script.write_text(JOB)
    out = tmp_path / "info.json"
    client = subprocess.Popen([sys.executable, str(script), str(out), "sleep"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert _wait_for(out.exists, 30)
    time.sleep(0.05)
    child = json.loads(out.read_text())["pid"]
    parent.kill()
    parent.wait()
    assert _wait_for(lambda: not _alive(server_pid), 10)
    assert not _alive(child) and not os.path.exists(sock)
    client.kill()
    client.wait()


def test_refusal_names_another_python_or_library(tmp_path):
    sig = warm.library_signature(Path(warm.__file__).parents[1])
    pkg = str(Path(warm.__file__).resolve().parents[1])
    req = {"python": sys.executable, "package": pkg, "env": {"A": "1", "_": "/bin/x"}}
    assert warm.refusal(req, {"A": "1", "SHLVL": "2"}, pkg, sig) is None  # shell bookkeeping
    assert "its Python is /other/python" in warm.refusal({**req, "python": "/other/python"},
                                                          {"A": "1"}, pkg, sig)
    assert "its qrmuscle is /elsewhere" in warm.refusal({**req, "package": "/elsewhere"},
                                                         {"A": "1"}, pkg, sig)
    assert "differs from the server's in A, B" in warm.refusal(req, {"A": "2", "B": "3"}, pkg,
                                                                 sig)


def test_a_changed_library_file_is_named(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    sig = warm.library_signature(pkg)
    assert warm.changed_sources(sig, pkg) == []
    (pkg / "sub" / "b.py").write_text("y = 22\n")  # another size
    assert warm.changed_sources(sig, pkg) == [str(pkg / "sub" / "b.py")]
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    os.utime(pkg / "sub" / "b.py", ns=(1, 1))  # same size, another time
    (pkg / "c.py").write_text("")
    assert warm.changed_sources(sig, pkg) == [str(pkg / "c.py"), str(pkg / "sub" / "b.py")]
    req = {"python": sys.executable, "package": str(pkg), "env": {}}
    assert "library source changed since the server started" in warm.refusal(req, {}, str(pkg),
                                                                              sig)


def test_a_jobs_cpu_is_found_by_its_run_window():
    rows = [{"kind": "job", "rule": "r", "wildcards": "muscle=m", "end_unix_s": 100.0,
             "cpu_s": 1.5},
            {"kind": "cold", "rule": "r", "wildcards": "muscle=m", "end_unix_s": 200.0,
             "cpu_s": 2.5},
            {"kind": "server", "rule": "-", "wildcards": "-", "end_unix_s": 200.1,
             "cpu_s": 9.0}]
    m = {"muscle": "m"}
    assert warm.job_cpu_s(rows, "r", m, 100.2, 3.0) == 1.5
    assert warm.job_cpu_s(rows, "r", m, 200.3, 1.0) == 2.5
    assert warm.job_cpu_s(rows, "r", m, 150.0, 5.0) is None  # a run without a server
    assert warm.job_cpu_s(rows, "r", {"muscle": "mm"}, 100.2, 3.0) is None
    assert warm.job_cpu_s(rows, "r", {"muscle": "m", "study": "s"}, 100.2, 3.0) is None
    assert warm.job_cpu_s(rows, "q", m, 100.2, 3.0) is None


def test_every_workflow_script_hands_over_first():
    """hand_over(globals()) before any other import: what a script imports before it is paid
    cold in every job."""
    for script in sorted(SCRIPTS.glob("*.py")):
        body = [n for n in ast.parse(script.read_text()).body
                if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))
                and not (isinstance(n, ast.ImportFrom) and n.module == "__future__")]
        first, second = (ast.unparse(n) for n in body[:2])
        assert first == "from qrmuscle.io.warm import hand_over", script.name
        assert second == "hand_over(globals())", script.name


def test_a_job_started_before_the_server_listens_waits_for_it(tmp_path, monkeypatch):
    """start_server as the Snakefile's onstart calls it; a job started at once (the server
    still importing) waits for it and runs warm; stop_server leaves nothing behind."""
    if warm.usable():
        pytest.skip(warm.usable())
    for var in (warm.SOCKET_VAR, warm.JOBS_VAR, warm.RUN_VAR, warm.DISABLE_VAR):
        monkeypatch.delenv(var, raising=False)  # restored after the test
    proc = warm.start_server(tmp_path / "state")
    sock = os.environ[warm.SOCKET_VAR]
    try:
        env = warm.server_env()  # a one-thread job's environment, as Snakemake sets it ...
        assert not os.path.exists(sock)  # not listening yet
        r, info = _job(tmp_path, env, "ok", shell_exe=warm.job_shell())  # ... in its shell
        assert r.returncode == 0, r.stderr
        assert info["ppid"] == proc.pid, r.stderr
        rows = warm.read_jobs(tmp_path / "state" / "jobs.tsv")
        assert [row["kind"] for row in rows] == ["job"]
    finally:
        warm.stop_server(proc)
    assert not os.path.exists(os.path.dirname(sock))  # socket, pid file and folder removed
    assert warm.read_jobs(tmp_path / "state" / "jobs.tsv")[-1]["kind"] == "server"


@pytest.mark.skipif(shutil.which("bash") is None, reason="no bash")
def test_a_job_of_an_activated_venv_runs_warm(tmp_path, monkeypatch):
    """An activated venv exports PS1 (and bash's prompt PS2, PS4 and IFS may be set); bash drops
    or resets them in the environment of a job's Python.  The server is started through the
    same shell, so such a job is not refused (it was: every job of a run from a venv shell ran
    cold, "its environment differs from the server's in PS1")."""
    if warm.usable():
        pytest.skip(warm.usable())
    for var in (warm.SOCKET_VAR, warm.JOBS_VAR, warm.RUN_VAR, warm.DISABLE_VAR):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("PS1", "(.venv) $ ")
    monkeypatch.setenv("PS2", "> ")
    monkeypatch.setenv("PS4", "++ ")
    bash = shutil.which("bash")
    proc = warm.start_server(tmp_path / "state", shell_exe=bash)
    try:
        r, info = _job(tmp_path, warm.server_env(), "ok", shell_exe=bash)
        assert r.returncode == 0, r.stderr
        assert "not used" not in r.stderr
        assert info["ppid"] == proc.pid and info["in_child"]
    finally:
        warm.stop_server(proc)


# What a job inherits from the process it runs in, beyond its imports: matplotlib's rcParams
# (backend included), NumPy's print options and floating-point error handling, pandas'
# options, the warnings filters, logging's root logger, the recursion limit.
STATE = '''
import json, logging, sys, warnings
{imports}
import matplotlib, numpy as np, pandas as pd
print(json.dumps({{
    "rcParams": {{k: "<unresolved>" if type(v) is object else repr(v)  # backend sentinel
                 for k, v in sorted(dict.items(matplotlib.rcParams))}},
    "printoptions": repr(np.get_printoptions()), "seterr": repr(np.geterr()),
    "pandas": {{k: repr(pd.get_option(k)) for k in pd._config.config._registered_options}},
    "warnings": sorted(map(repr, warnings.filters)),  # their order follows the imports'
    "logging": [logging.root.level, repr(logging.root.handlers)],
    "recursionlimit": sys.getrecursionlimit(), "modules": sorted(sys.modules),
}}))
'''


def test_the_servers_preload_leaves_a_fresh_interpreters_state():
    """A forked child inherits the server's process-wide state.  After every preload step it
    must be that of a fresh interpreter that imported the same third-party libraries (what a
    cold job that does not import report.figures sees).  report.figures set font.size 9 and
    the Agg backend at import: preloaded, it changed the lever figures' bytes (NOT_PRELOADED)."""
    third_party = [m for m in warm.PRELOAD + warm.PRELOAD_LATER
                   if not m.startswith(("<", "qrmuscle"))]
    served = ("import qrmuscle.io.warm as w\nw.preload()\n"
              "for step in w.preload_later():\n    step()")
    fresh = "\n".join(f"import {m}" for m in third_party)

    def state(imports):
        r = subprocess.run([sys.executable, "-c", STATE.format(imports=imports)],
                           capture_output=True, text=True, timeout=300, cwd=REPO,
                           env={**os.environ, "MPLBACKEND": ""})
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout.splitlines()[-1])

    a, b = state(served), state(fresh)
    assert set(b["modules"]) - set(a["modules"]) == set()  # the server imported them all
    assert "qrmuscle.physics.model" in a["modules"]  # ... and the library
    for key in ("rcParams", "printoptions", "seterr", "pandas", "warnings", "logging",
                "recursionlimit"):
        if isinstance(a[key], dict):
            diff = {k: (a[key].get(k), b[key].get(k)) for k in set(a[key]) | set(b[key])
                    if a[key].get(k) != b[key].get(k)}
            assert not diff, f"{key} after the server's preload differs: {diff}"
        else:
            assert a[key] == b[key], key
    assert not warm.NOT_PRELOADED & set(a["modules"])


# A figure as the figure jobs draw one (report.figures: Agg, font.size 9; text, mathtext, a
# legend), its PNG's digest printed; {warm} runs before, where the server's warm-up would.
FIGURE = """
import hashlib, io
{warm}
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
plt.rcParams.update({{"font.size": 9}})
fig, ax = plt.subplots(figsize=(4.0, 3.0))
ax.plot([0.0, 1.0, 2.0], [1.0, 0.2, 2.0], "o-", label=r"$\\kappa_v = 0.5$ (Eq. 7)")
ax.set_xlabel(r"$-v_\\mathrm{{CE}}$ (m s$^{{-1}}$)")
ax.set_ylabel(r"$F_\\mathrm{{SE}}$ (N)")
ax.set_title("Fig. 3  QR$_F$")
ax.legend()
buf = io.BytesIO()
fig.savefig(buf, format="png", dpi=150, metadata={{"Software": None}})
print(hashlib.sha256(buf.getvalue()).hexdigest())
"""


def test_the_matplotlib_warm_up_leaves_a_figures_bytes_as_they_were():
    """warm_up_matplotlib (a server preload step) only fills caches: a figure drawn after it,
    at report.figures' settings, has the bytes of the same figure drawn in a fresh process."""
    def digest(warm_up):
        r = subprocess.run([sys.executable, "-c", FIGURE.format(warm=warm_up)],
                           capture_output=True, text=True, timeout=120, cwd=REPO,
                           env={**os.environ, "MPLBACKEND": ""})
        assert r.returncode == 0, r.stderr
        return r.stdout.split()[-1]

    assert digest("import qrmuscle.io.warm as w\nw.warm_up_matplotlib()") == digest("")


# A Snakemake script job as Snakemake writes it: one preamble line (here it only records which
# process ran it), then the script.
PREAMBLE = 'import os; open({log!r}, "a").write(f"{{os.getpid()}}\\n")  # preamble\n'


def _snakemake_job(tmp_path, env, what="ok"):
    """JOB behind a preamble, at .snakemake/scripts/tmp<x>.job.py, run through the job shell
    as Snakemake runs it; returns (result, info, pids that ran the preamble)."""
    folder = tmp_path / ".snakemake" / "scripts"
    folder.mkdir(parents=True, exist_ok=True)
    script = folder / "tmpa1b2c3.job.py"
    log = tmp_path / "preamble.log"
    log.unlink(missing_ok=True)
    script.write_text(PREAMBLE.format(log=str(log)) + JOB)
    out = tmp_path / "info.json"
    out.unlink(missing_ok=True)
    cmd = [warm.job_shell(), "-c", shlex.join([sys.executable, str(script), str(out), what])]
    r = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    info = json.loads(out.read_text()) if out.exists() else None
    pids = [int(x) for x in log.read_text().split()] if log.exists() else []
    return r, info, pids


@pytest.fixture()
def started(tmp_path, monkeypatch):
    """start_server as the Snakefile's onstart calls it (so the jobs' PYTHONPATH has the
    start-up hook); yields (its process, jobs.tsv, the environment of its jobs); stops it and
    checks PYTHONPATH is back."""
    if warm.usable():
        pytest.skip(warm.usable())
    for var in (warm.SOCKET_VAR, warm.JOBS_VAR, warm.RUN_VAR, warm.DISABLE_VAR):
        monkeypatch.delenv(var, raising=False)
    before = os.pathsep.join(filter(None, [os.environ.get("PYTHONPATH"), "/some/where/else"]))
    monkeypatch.setenv("PYTHONPATH", before)
    proc = warm.start_server(tmp_path / "state")
    env = warm.server_env()  # now: pytest changes PYTEST_CURRENT_TEST between test phases
    assert os.environ["PYTHONPATH"] == os.pathsep.join([str(warm.SITE_DIR), before])
    try:
        yield proc, tmp_path / "state" / "jobs.tsv", env
    finally:
        warm.stop_server(proc)
    assert os.environ["PYTHONPATH"] == before


def test_a_snakemake_script_job_is_handed_over_before_its_preamble(started, tmp_path):
    """The start-up hook (workflow/warm_site/sitecustomize.py) hands the job over before
    Snakemake's preamble runs: the preamble runs once, in the server's child, never in the
    client; the child tells the client the rule and wildcards for jobs.tsv."""
    proc, jobs, env = started
    r, info, pids = _snakemake_job(tmp_path, env)
    assert r.returncode == 0, r.stderr
    assert info["ppid"] == proc.pid and info["in_child"]
    assert pids == [info["pid"]]  # the preamble ran in the child only
    assert "hello from the job" in r.stdout and "not used" not in r.stderr
    row = warm.read_jobs(jobs)[-1]
    assert (row["kind"], row["rule"], row["wildcards"]) == ("job", "test_rule", "muscle=m")
    r, info, pids = _snakemake_job(tmp_path, env, "exit3")  # the child's status, as before
    assert r.returncode == 3 and pids == [info["pid"]]


def test_a_job_the_server_refuses_early_runs_cold_once_and_says_why(started, tmp_path):
    proc, jobs, env = started
    r, info, pids = _snakemake_job(tmp_path, {**env, "SOME_SETTING": "x"})
    assert r.returncode == 0, r.stderr
    assert not info["in_child"] and pids == [info["pid"]]  # the client ran preamble and job
    assert r.stderr.count("qrmuscle warm start not used for rule test_rule: its environment "
                          "differs from the server's in SOME_SETTING;") == 1
    row = warm.read_jobs(jobs)[-1]
    assert (row["kind"], row["rule"], row["wildcards"]) == ("cold", "test_rule", "muscle=m")


def test_the_start_up_hook_runs_the_sitecustomize_it_hides(tmp_path):
    """Only Snakemake's script jobs are touched: a Python started with the hook on its path
    (a plain script, ``-c``) runs the sitecustomize the hook hides, and nothing else."""
    other = tmp_path / "other"
    other.mkdir()
    (other / "sitecustomize.py").write_text(
        "import os\nopen(os.environ['MARK'], 'a').write('ran\\n')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(warm.SITE_DIR), str(other)]),
           "MARK": str(tmp_path / "mark"), warm.SOCKET_VAR: str(tmp_path / "no-server")}
    script = tmp_path / "plain.py"
    script.write_text("import sitecustomize, sys\nprint(sitecustomize.__file__)\n")
    r = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == os.path.join(warm.SITE_DIR, "sitecustomize.py")
    r = subprocess.run([sys.executable, "-c", "pass"], env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "mark").read_text() == "ran\nran\n"
