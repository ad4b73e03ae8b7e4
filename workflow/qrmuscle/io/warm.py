"""Warm start of the workflow's script jobs (issue 23): one interpreter that has imported the
stack once, forked afresh for every job of a local run.

Why: a job of this workflow does 0.05-2 s of work, and importing NumPy, pandas, pyarrow,
matplotlib, lmfit (scipy.stats) and numba before it cost it 0.3-1.1 s of CPU, 30 times per
default run (docs/performance.md, "Warm start").  Here the Snakefile's ``onstart`` starts one
server (``start_server``) for a local, non-dry run.  It imports what every job imports
(``PRELOAD``: NumPy, pandas, pyarrow), listens on a Unix socket in a private directory, and
imports the rest (``PRELOAD_LATER``: numba, the library, matplotlib, lmfit), one module at a
time; a job that arrives meanwhile is forked when they are all loaded.  Each script's first
statement, ``hand_over(globals())``, connects and passes the job (its script file, working
directory, environment, ``sys.argv``/``sys.path`` and its stdin/stdout/stderr descriptors).
The server forks a child per job, and the child runs the script, whole, as ``__main__``.
The client, the process Snakemake started, waits and exits with the child's exit status.

What keeps an artefact the same bytes as a cold job's:

- the child is forked from the server's state right after the imports, never from a process
  that ran a job before, so no job sees another's state;
- the imports change no process-wide state a job would inherit: modules that do at import
  (``report.figures`` sets matplotlib's rcParams) are ``NOT_PRELOADED``;
- a job is refused (the client then runs it itself, cold, and says why on stderr) when its
  environment differs from the server's in any variable but the shell's own bookkeeping
  (``IGNORED_ENV``; the thread-count variables Snakemake sets for a ``threads: 2`` rule are
  such a difference; the server is started through the shell Snakemake runs jobs in, so what
  that shell drops or resets, bash's ``PS1`` of an activated venv, is the same), when its
  Python or its ``qrmuscle`` package is another, or when a library source file changed since
  the server imported it;
- tests/test_trust.py compares a cold ``-j1`` run with the warm ``-j2`` run byte by byte, and
  the SLURM check (no server on a cluster) compares every artefact with a warm local run.

What it does not do: it never runs on a cluster executor, in a dry run, with ``--no-hooks``, off
Linux, or with ``QRMUSCLE_NO_WARM=1``.  A killed client (Snakemake cancelling a job) gets its
child killed (SIGTERM, SIGKILL after ``KILL_GRACE_S``); a server whose Snakemake died exits and
kills its children.

Accounting: Snakemake's ``benchmark:`` file measures the process it started, the client, so it
does not see a warm job's work.  Every job of a warm run therefore appends one line to
``jobs.tsv`` in the state directory (``.snakemake/qrmuscle/warm/``): the client's CPU and the
forked child's (``os.wait4``), or, for a job run cold, its whole CPU at exit.  The server adds
its own line when it stops.  ``tools/bench_commits.py`` sums these lines.

Only the standard library is imported here: the client must stay light.
"""

from __future__ import annotations

import marshal
import os
import resource
import socket
import struct
import sys
import time

# A client (the process Snakemake starts for a job) imports only the modules above; those of
# the server and of start_server are imported in the functions that use them (9 ms less per job;
# pathlib and json, whose import brings re, 15-20 ms more: messages are marshal's, _encode)
TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing (6 ms)
if TYPE_CHECKING:
    import subprocess

SOCKET_VAR = "QRMUSCLE_WARM_SOCKET"  # the server's socket, set for the jobs by start_server
JOBS_VAR = "QRMUSCLE_WARM_JOBS"  # the accounting file (jobs.tsv)
STATE_DIR = ".snakemake/qrmuscle/warm"  # in the working directory: server.log, jobs.tsv
DISABLE_VAR = "QRMUSCLE_NO_WARM"  # "1": no server, every job cold
RUN_VAR = "QRMUSCLE_WARM_RUN"  # names the Snakemake call in jobs.tsv: "<its pid>-<its start>"
# Variables a shell sets for itself: they differ between the client and the server and nothing
# reads them.
IGNORED_ENV = frozenset({"_", "SHLVL", "PWD", "OLDPWD"})
# Snakemake sets these for every job to its rule's `threads:`.  The server is started with the
# value of a one-thread rule, so BLAS and OpenMP start single-threaded as in such a job.
THREAD_VARS = ("OMP_NUM_THREADS", "GOTO_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
# ... and these to the job's tmpdir resource (by default the system's temporary directory).
TMP_VARS = ("TMPDIR", "TEMP", "TMP", "TEMPDIR")
# What the jobs import.  First what every job needs (before the server listens), then, one import
# at a time after it listens, the rest in the order a run's jobs need it: numba, then the rig's
# kernel compiled in a helper process (start_kernel_compile) while the server goes on with the
# library's modules floor by floor (but NOT_PRELOADED, below), matplotlib, the fits' libraries,
# and last the kernel loaded from the cache the helper wrote (finish_kernel_compile).  A job
# that arrives meanwhile is forked only when all of them are loaded (about 3 s after the server
# starts, about 4 s in a fresh clone, where the kernel is compiled): forked earlier, it
# imported what it lacked itself, the server too, and that second copy cost an extra muscle's
# jobs 0.7-1 s of CPU (beyond_design and beyond_manifold, which start first, loaded the kernel
# and the library again).
PRELOAD = ("numpy", "pandas", "pyarrow", "pyarrow.parquet", "yaml", "snakemake.script",
           "snakemake.logging", "snakemake.iocontainers")
PRELOAD_LATER = ("numba", "qrmuscle.io.warm:start_kernel_compile", "<library>", "matplotlib",
                 "matplotlib.pyplot", "qrmuscle.io.warm:warm_up_matplotlib", "scipy.optimize",
                 "scipy.stats", "lmfit", "qrmuscle.io.artefacts:package_versions",
                 "qrmuscle.io.warm:finish_kernel_compile")
# Library modules the server never imports: importing them changes process-wide state that a
# job inherits (report.figures selects the Agg backend and sets matplotlib's rcParams, font.size
# 9; the other two import it).  A job that needs them imports them in its child, as a cold job
# does; one that does not (lever_analysis's figures, drawn at matplotlib's defaults) sees the
# defaults, as cold.  Preloaded, they made the lever figures' bytes differ between a warm run
# and a cold one (the SLURM check, 2026-12-23).  tests/test_warm.py checks that the server's
# state after every preload step is a fresh interpreter's.
NOT_PRELOADED = frozenset({"qrmuscle.report.figures", "qrmuscle.report.figures_beyond",
                           "qrmuscle.report.figures_structure"})
JOBS_HEADER = "kind\trule\twildcards\tclient_cpu_s\tchild_cpu_s\twall_s\tend_unix_s\trun\n"
KILL_GRACE_S = 5.0  # SIGTERM to SIGKILL, for a child whose client went away
# A job that starts while the server imports waits for it this long at most (its first stage
# takes about 1 s): the imports it would pay cold cost more than the wait.
START_WAIT_S = 10.0
_HEADER = struct.Struct("!I")  # the request's length, sent with the client's descriptors

_IN_CHILD = False  # True in a forked child: hand_over returns and the script goes on
_CHILD_JOB: dict = {}  # in a child: the job's rule and wildcards, told to its client at the end
# The start-up hook's attempt (hand_over_early) in a client that then runs its job itself:
# {"t0": when it began, "refused": the server's reason, if it refused}
_EARLY: dict | None = None
# The folder of the start-up hook (workflow/warm_site/sitecustomize.py), put first on the jobs'
# PYTHONPATH by start_server
SITE_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.realpath(__file__)))), "warm_site")


# --- the client: the process Snakemake started ---------------------------------------------------


def hand_over(namespace: dict) -> None:
    """A script's first statement.  In a job of a warm local run: have the server's fork run
    this script and exit with its status (never returns).  Otherwise (no server, a refusal, the
    forked child itself, a script run on its own for debugging): return, and the script runs
    here.  ``namespace`` is the script's ``globals()``."""
    if "snakemake" not in namespace:
        return
    smk = namespace["snakemake"]
    rule, wildcards = str(smk.rule), ",".join(f"{k}={v}" for k, v in smk.wildcards.items())
    if _IN_CHILD:
        _CHILD_JOB.update(rule=rule, wildcards=wildcards)
        return
    path = os.environ.get(SOCKET_VAR)
    if not path:
        return
    if _EARLY is not None:  # the start-up hook asked already: the job runs here
        if "refused" in _EARLY:
            print(f"qrmuscle warm start not used for rule {rule}: {_EARLY['refused']}; "
                  "running it in this process", file=sys.stderr)
        _account_cold(rule, wildcards, _EARLY["t0"])
        return
    t0 = time.monotonic()
    conn = _connect(path)
    if conn is None:
        _account_cold(rule, wildcards, t0)
        return
    script = namespace.get("__real_file__", namespace.get("__file__"))
    with conn, conn.makefile("rb") as replies:
        reply = _request(conn, replies, script, list(sys.path))
        if "refused" in reply:
            print(f"qrmuscle warm start not used for rule {rule}: {reply['refused']}; "
                  "running it in this process", file=sys.stderr)
            _account_cold(rule, wildcards, t0)
            return
        _finish(replies, reply, t0, rule, wildcards)


def hand_over_early(script: str) -> None:
    """The start-up hook's hand-over (``workflow/warm_site/sitecustomize.py``), before
    Snakemake's preamble has run: as ``hand_over``, with the script's own path and the
    ``sys.path`` Python will give it (its folder first); the rule and wildcards, which only
    the unpickled job knows, come back from the child.  Where the server does not take the
    job, it returns and records why: the script's ``hand_over`` then runs the job here."""
    global _EARLY
    path = os.environ.get(SOCKET_VAR)
    if _IN_CHILD or not path or usable():
        return
    t0 = time.monotonic()
    conn = _connect(path)
    if conn is None:
        _EARLY = {"t0": t0}
        return
    with conn, conn.makefile("rb") as replies:
        reply = _request(conn, replies, script, [os.path.dirname(script), *sys.path])
        if "refused" in reply:
            _EARLY = {"t0": t0, "refused": reply["refused"]}
            return
        _finish(replies, reply, t0, None, None)


def _finish(replies, reply, t0: float, rule, wildcards) -> None:
    """Wait for the accepted job's status, account it, exit with it (never returns)."""
    done = reply
    try:  # the child's own last word, or the server's (it reaps a child that crashed)
        while "status" not in done:
            done = _read_message(replies)
    except (OSError, ValueError) as e:
        done = {"status": 1, "child_cpu_s": float("nan"), "error": str(e)}
    rule = rule if rule is not None else done.get("rule", "")
    wildcards = wildcards if wildcards is not None else done.get("wildcards", "")
    if "error" in done:
        print(f"qrmuscle warm start: lost the server running rule {rule}: {done['error']}",
              file=sys.stderr)
    _append(JOBS_VAR, "job", rule, wildcards, _own_cpu_s(), done["child_cpu_s"],
            time.monotonic() - t0)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(done["status"]))  # the script's own code ran in the child, never here


def _connect(path: str) -> socket.socket | None:
    """A connection to the server, or None when it is not listening (it took too long to
    start, died or has stopped)."""
    try:
        if not _wait_for_socket(path, START_WAIT_S):
            return None
        conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        conn.connect(path)
    except OSError:
        return None
    return conn


def _wait_for_socket(path: str, timeout_s: float) -> bool:
    """Wait while the server is alive and not yet listening (its first imports, about 1 s
    at the start of a run); True once it listens."""
    pidfile = os.path.join(os.path.dirname(path), "pid")
    t0 = time.monotonic()
    while not os.path.exists(path):
        try:
            with open(pidfile) as f:
                os.kill(int(f.read()), 0)
        except (OSError, ValueError):  # no server (it removes its pid file when it stops)
            return False
        if time.monotonic() - t0 > timeout_s:
            return False
        time.sleep(0.02)
    return True


def _request(conn: socket.socket, replies, script: str, sys_path: list) -> dict:
    import qrmuscle

    req = {
        "script": script,
        "cwd": os.getcwd(),
        "env": dict(os.environ),
        "argv": list(sys.argv),
        "path": sys_path,
        "python": sys.executable,
        "package": os.path.dirname(os.path.realpath(qrmuscle.__file__)),
    }
    data = marshal.dumps(req, MARSHAL_VERSION)
    sys.stdout.flush()
    sys.stderr.flush()
    socket.send_fds(conn, [_HEADER.pack(len(data))], [0, 1, 2])
    conn.sendall(data)
    return _read_message(replies)


# The messages: a request is marshal's bytes of a dict after its length (_HEADER); a reply is a
# line, the hex digits of marshal's bytes of a dict (no newline inside).  Version 4 is read by
# every Python 3.4+, so a client of another Python is refused with its reason, not garbled; only
# this user's processes connect (SO_PEERCRED).  marshal is built in, json costs a client re.
MARSHAL_VERSION = 4


def _encode(msg: dict) -> bytes:
    """One reply line."""
    return marshal.dumps(msg, MARSHAL_VERSION).hex().encode() + b"\n"


def _read_message(replies) -> dict:
    """The next message, one line (the server's and the child's lines never share a write,
    so they never interleave)."""
    line = replies.readline()
    if not line.endswith(b"\n"):
        raise ValueError("the server closed the connection")
    try:
        msg = marshal.loads(bytes.fromhex(line[:-1].decode("ascii")))
    except (EOFError, TypeError) as e:  # garbled: as a lost server (ValueError), not a crash
        raise ValueError(f"a reply that is not a message: {e}") from None
    if not isinstance(msg, dict):  # ValueError: what every caller takes for a lost server
        raise ValueError("a reply that is not a message")  # noqa: TRY004
    return msg


def _own_cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def _account_cold(rule: str, wildcards: str, t0: float) -> None:
    """A job run in its own process: its whole CPU, written when it exits."""
    import atexit

    atexit.register(lambda: _append(JOBS_VAR, "cold", rule, wildcards, _own_cpu_s(), 0.0,
                                    time.monotonic() - t0))


def _append(var: str, kind: str, rule: str, wildcards: str, client_cpu_s: float,
            child_cpu_s: float, wall_s: float) -> None:
    target = os.environ.get(var)
    if not target:
        return
    line = (f"{kind}\t{rule}\t{wildcards}\t{client_cpu_s:.4f}\t{child_cpu_s:.4f}\t{wall_s:.4f}"
            f"\t{time.time():.3f}\t{os.environ.get(RUN_VAR, '-')}\n")
    fd = os.open(target, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line.encode())  # one write of one short line: whole under O_APPEND
    finally:
        os.close(fd)


def read_jobs(path) -> list[dict]:
    """The lines of a ``jobs.tsv`` as dicts (CPU, wall and end time in seconds, as floats;
    ``cpu_s``: the job's whole CPU, client and child).  No file: no lines."""
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        return []
    rows = []
    lines = path.read_text().splitlines()
    keys = lines[0].split("\t")
    for line in lines[1:]:
        row = dict(zip(keys, line.split("\t")))
        for k in ("client_cpu_s", "child_cpu_s", "wall_s", "end_unix_s"):
            row[k] = float(row[k])
        row["cpu_s"] = row["client_cpu_s"] + row["child_cpu_s"]
        rows.append(row)
    return rows


def job_cpu_s(rows: list[dict], rule: str, wildcards: dict, end_unix_s: float, wall_s: float,
              slack_s: float = 1.0) -> float | None:
    """The CPU of the run of the job of ``rule`` with ``wildcards`` that ended at ``end_unix_s``
    after ``wall_s`` (its Snakemake benchmark file's time and ``s``), from the accounting
    ``rows``; None when no line of that run is there (it ran without a server).  A line counts
    when it was written within that run, ``slack_s`` either side; of several, the last."""
    want = {f"{k}={v}" for k, v in wildcards.items()}
    found = None
    for r in rows:
        if (r["kind"] in ("job", "cold") and r["rule"] == rule
                and set(r["wildcards"].split(",")) == want
                and end_unix_s - wall_s - slack_s <= r["end_unix_s"] <= end_unix_s + slack_s):
            found = r["cpu_s"]
    return found


# --- starting and stopping, from the Snakefile --------------------------------------------------


def usable() -> str | None:
    """Why there can be no warm server here (None: there can)."""
    if os.environ.get(DISABLE_VAR) == "1":
        return f"{DISABLE_VAR}=1"
    if not sys.platform.startswith("linux") or not hasattr(socket, "send_fds"):
        return "not Linux"
    return None


def server_env(environ=None) -> dict:
    """The environment of the server: that of a one-thread job of Snakemake's shell."""
    import tempfile

    env = dict(os.environ if environ is None else environ)
    for k in THREAD_VARS:
        env[k] = "1"
    tmp = env.get("TMPDIR", tempfile.gettempdir())  # Snakemake's default tmpdir resource
    for k in TMP_VARS:
        env[k] = tmp
    return env


def job_shell() -> str:
    """The shell Snakemake runs a job's command in: its ``shell.executable`` (bash where there
    is one), else ``/bin/sh`` (``subprocess``'s ``shell=True``)."""
    try:
        from snakemake.shell import shell
    except ImportError:
        return "/bin/sh"
    return shell.get_executable() or "/bin/sh"


def start_server(state_dir, shell_exe: str | None = None) -> subprocess.Popen | None:
    """Start the server for this Snakemake process; the jobs find it by ``SOCKET_VAR``.

    ``state_dir`` receives ``server.log`` (started afresh) and ``jobs.tsv`` (appended).  The
    server is started through ``shell_exe`` (default ``job_shell()``), which then execs Python,
    so that its environment is what that shell hands a job's Python: bash drops ``PS1`` and
    ``PS2`` (an activated venv exports ``PS1``) and resets ``PS4`` and ``IFS``.  Returns the
    server's process (None when ``usable()`` says no).  Does not wait for it: a job that starts
    before it listens waits for it (``START_WAIT_S`` at most, and only while it lives)."""
    import subprocess
    import tempfile
    from pathlib import Path

    if usable():
        return None
    state = Path(state_dir)
    state.mkdir(parents=True, exist_ok=True)
    jobs = state / "jobs.tsv"  # appended by every warm run in this working directory
    if not jobs.is_file():
        jobs.write_text(JOBS_HEADER)
    os.environ[RUN_VAR] = f"{os.getpid()}-{time.time():.0f}"
    sock_dir = tempfile.mkdtemp(prefix="qrmw-")  # mode 0700; short enough for a socket path
    sock = os.path.join(sock_dir, "s")
    os.environ[JOBS_VAR] = str(jobs.resolve())
    os.environ[SOCKET_VAR] = sock  # before the server's environment is taken: both have it
    _PYTHONPATH_BEFORE[:] = [os.environ.get("PYTHONPATH")]
    os.environ["PYTHONPATH"] = os.pathsep.join(  # the jobs' start-up hook (hand_over_early)
        [str(SITE_DIR)] + ([_PYTHONPATH_BEFORE[0]] if _PYTHONPATH_BEFORE[0] else []))
    env = server_env()
    log = open(state / "server.log", "w")
    try:
        proc = subprocess.Popen(  # the shell execs Python: proc.pid is the server's pid
            [shell_exe or job_shell(), "-c", 'exec "$@"', "qrmuscle-warm", sys.executable,
             "-c", "from qrmuscle.io.warm import main; main()", sock, str(os.getpid())],
            env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True)  # a Ctrl-C reaches Snakemake, which stops it
    except OSError:
        os.environ.pop(SOCKET_VAR)
        _restore_pythonpath()
        raise
    finally:
        log.close()
    with open(os.path.join(sock_dir, "pid"), "w") as f:  # jobs wait while this pid imports
        f.write(str(proc.pid))
    return proc


_PYTHONPATH_BEFORE: list = []  # PYTHONPATH as it was before start_server put SITE_DIR first


def _restore_pythonpath() -> None:
    if _PYTHONPATH_BEFORE:
        before = _PYTHONPATH_BEFORE.pop()
        if before is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = before


def stop_server(proc: subprocess.Popen | None, timeout_s: float = 30.0) -> None:
    """Stop the server (it kills any child still running) and wait for it, so that its CPU is
    counted in Snakemake's own (RUSAGE_CHILDREN)."""
    import subprocess

    for var in (SOCKET_VAR, JOBS_VAR, RUN_VAR):
        os.environ.pop(var, None)
    _restore_pythonpath()
    if proc is None or proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


# --- the server -------------------------------------------------------------------------------


def library_signature(package_dir) -> dict:
    """(mtime in ns, size) of every source file of the package: what the server imported."""
    from pathlib import Path

    out = {}
    for p in sorted(Path(package_dir).rglob("*.py")):
        st = p.stat()
        out[str(p)] = (st.st_mtime_ns, st.st_size)
    return out


def changed_sources(signature: dict, package_dir) -> list[str]:
    """The library's source files that differ from ``signature`` (added, removed or edited)."""
    now = library_signature(package_dir)
    return sorted(k for k in set(now) | set(signature) if now.get(k) != signature.get(k))


def refusal(req: dict, env: dict, package_dir: str, signature: dict) -> str | None:
    """Why the server must not run this job (None: it may)."""
    if req["python"] != sys.executable:
        return f"its Python is {req['python']}, the server's {sys.executable}"
    if req["package"] != package_dir:
        return f"its qrmuscle is {req['package']}, the server's {package_dir}"
    keys = sorted(k for k in (set(req["env"]) | set(env)) - IGNORED_ENV
                  if req["env"].get(k) != env.get(k))
    if keys:
        return "its environment differs from the server's in " + ", ".join(keys)
    changed = changed_sources(signature, package_dir)
    if changed:
        return f"library source changed since the server started: {changed[0]}"
    return None


# The kernel helper (start_kernel_compile): its pid while it runs, and the CPU seconds of the
# helpers reaped (added to the server's line of jobs.tsv)
_KERNEL_HELPER: dict = {"pid": None, "cpu_s": 0.0}
# What compiles the kernel, or loads it from numba's cache, named as PRELOAD_LATER names its
# steps: io is the bottom floor and imports the rig only by name, at run time
KERNEL_COMPILE = "qrmuscle.rig.kernel:compile_ahead"


def _call(step: str) -> None:
    """Call ``module:function`` (a preload step's name)."""
    import importlib

    mod, func = step.split(":")
    getattr(importlib.import_module(mod), func)()


def start_kernel_compile() -> None:
    """Fork a helper that compiles the rig kernel into numba's cache (``compile_ahead``)
    while the server goes on importing the library, matplotlib and lmfit on the other core;
    ``finish_kernel_compile``, the last preload step, waits for it and loads the kernel from
    the cache.  In a fresh clone the compile is 2-3 s of CPU that every job waited for with
    one core idle; forked before anything was compiled (numba imported, no LLVM code made),
    the helper only writes the cache files, which numba writes whole or not at all.  Where the
    cache cannot be written the server compiles the kernel itself, as before."""
    pid = os.fork()
    if pid == 0:  # the helper: compile, write the cache, leave without the server's clean-up
        code = 1
        try:
            _call(KERNEL_COMPILE)
            code = 0
        finally:
            os._exit(code)
    _KERNEL_HELPER["pid"] = pid


def finish_kernel_compile() -> None:
    """Wait for ``start_kernel_compile``'s helper, count its CPU, then compile the kernel or
    load it from the cache the helper wrote (``rig.kernel.compile_ahead``)."""
    pid, _KERNEL_HELPER["pid"] = _KERNEL_HELPER["pid"], None
    if pid is not None:
        try:
            _, _, usage = os.wait4(pid, 0)
            _KERNEL_HELPER["cpu_s"] += usage.ru_utime + usage.ru_stime
        except ChildProcessError:
            pass
    _call(KERNEL_COMPILE)


def warm_up_matplotlib() -> None:
    """Draw one small figure with text, mathtext and a legend to PNG in memory, so that what
    matplotlib loads on a process's first draw (the font files and their FreeType faces, the
    mathtext parser, the Agg backend, Pillow's PNG writer) is loaded once, here, not in every
    figure job: 0.06-0.1 s of CPU per figure job (2026-12-24).  At matplotlib's defaults,
    without pyplot (no figure manager, no backend chosen) and without a change of rcParams:
    only caches are filled, which a job's own first draw fills the same way;
    tests/test_warm.py checks that a figure drawn after it has the bytes of one drawn
    without it."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.0, 1.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([0.0, 1.0], [0.0, 1.0], label=r"$\kappa_v$")
    ax.set_xlabel(r"$v_\mathrm{max}$ (m s$^{-1}$)")
    ax.set_title("warm-up")
    ax.legend()
    fig.savefig(io.BytesIO(), format="png")


def preload() -> None:
    """The first stage: PRELOAD."""
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)


def preload_later():
    """The steps of the second stage (PRELOAD_LATER), one import each: ``<library>`` is every
    library module but ``NOT_PRELOADED``, bottom floor first; ``module:function`` calls the
    function (the rig kernel compiled in a helper process and then loaded from numba's cache,
    once: 2-3 s of CPU in a fresh clone, where every emulating job would otherwise compile
    it)."""
    import importlib

    import qrmuscle

    from .sources import all_modules

    for name in PRELOAD_LATER:
        if ":" in name:  # module:function, called
            yield lambda name=name: _call(name)
        elif name == "<library>":
            floor = {f: i for i, f in enumerate(qrmuscle.FLOORS)}
            mods = sorted(set(all_modules()) - NOT_PRELOADED,
                          key=lambda m: (floor.get(m.split(".")[1], -1) if "." in m else -1,
                                         m))
            for mod in mods:
                yield lambda mod=mod: importlib.import_module(mod)
        else:
            yield lambda name=name: importlib.import_module(name)


def serve(sock_path: str, parent_pid: int) -> None:
    """Import, listen on ``sock_path``, fork a child per request until SIGTERM or until the
    parent process (Snakemake) is gone."""
    import selectors
    import signal
    from pathlib import Path

    t0 = time.monotonic()
    stopping = []
    signal.signal(signal.SIGTERM, lambda *_: stopping.append(True))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Snakemake stops the server, not a Ctrl-C
    import qrmuscle

    package_dir = str(Path(qrmuscle.__file__).resolve().parent)
    signature = library_signature(package_dir)
    preload()
    env = dict(os.environ)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    tmp = sock_path + ".tmp"
    listener.bind(tmp)
    listener.listen(64)
    os.replace(tmp, sock_path)  # jobs connect only once everything is imported
    print(f"server pid {os.getpid()} listening on {sock_path} after "
          f"{time.monotonic() - t0:.2f} s ({_own_cpu_s():.2f} s CPU)", flush=True)
    sel = selectors.DefaultSelector()
    sel.register(listener, selectors.EVENT_READ)
    children: dict[int, dict] = {}  # pid -> {"conn", "killed_at"}
    later = list(preload_later())
    try:
        while not stopping and os.getppid() == parent_pid:
            if later:  # the next import; a job waiting to connect is forked after the last
                later.pop(0)()
                if not later:
                    print(f"everything imported after {time.monotonic() - t0:.2f} s "
                          f"({_own_cpu_s():.2f} s CPU)", flush=True)
                continue
            events = sel.select(timeout=0.05)
            for key, _ in events:
                if key.fileobj is listener:
                    _accept(listener, sel, children, env, package_dir, signature)
                else:  # a client's end closed (killed by Snakemake): stop its child
                    pid = key.data
                    if pid in children and children[pid]["killed_at"] is None:
                        _kill(pid, signal.SIGTERM)
                        children[pid]["killed_at"] = time.monotonic()
                    sel.unregister(key.fileobj)
            _reap(children, sel)
            for pid, c in children.items():
                if c["killed_at"] is not None and time.monotonic() - c["killed_at"] > KILL_GRACE_S:
                    _kill(pid, signal.SIGKILL)
    finally:
        for pid in children:
            _kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + KILL_GRACE_S
        while children and time.monotonic() < deadline:
            _reap(children, sel)
            time.sleep(0.02)
        for pid in list(children):
            _kill(pid, signal.SIGKILL)
        while children:
            _reap(children, sel)
            time.sleep(0.02)
        listener.close()
        for p in (sock_path, os.path.join(os.path.dirname(sock_path), "pid")):
            try:
                os.unlink(p)
            except OSError:
                pass
        try:
            os.rmdir(os.path.dirname(sock_path))
        except OSError:
            pass
        _append(JOBS_VAR, "server", "-", "-", 0.0, _own_cpu_s() + _KERNEL_HELPER["cpu_s"],
                time.monotonic() - t0)


def _kill(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _reap(children: dict, sel) -> None:
    while children:
        try:
            pid, status, usage = os.wait4(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        c = children.pop(pid, None)
        if c is None:
            continue
        code = os.waitstatus_to_exitcode(status)
        if code < 0:  # killed by a signal, as a shell reports it
            code = 128 - code
        msg = {"status": code, "child_cpu_s": usage.ru_utime + usage.ru_stime}
        try:
            sel.unregister(c["conn"])
        except (KeyError, ValueError):
            pass
        try:
            c["conn"].sendall(_encode(msg))
        except OSError:
            pass
        c["conn"].close()


def _accept(listener, sel, children, env, package_dir, signature) -> None:
    import selectors

    conn, _ = listener.accept()
    conn.settimeout(10.0)
    fds = []
    try:
        creds = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
        _, uid, _ = struct.unpack("3i", creds)
        if uid != os.getuid():
            conn.close()
            return
        head, fds, _, _ = socket.recv_fds(conn, _HEADER.size, 3)
        while len(head) < _HEADER.size:
            more = conn.recv(_HEADER.size - len(head))
            if not more:
                raise ValueError("short request")
            head += more
        (n,) = _HEADER.unpack(head)
        data = b""
        while len(data) < n:
            more = conn.recv(n - len(data))
            if not more:
                raise ValueError("short request")
            data += more
        req = marshal.loads(data)
        if not isinstance(req, dict):
            raise TypeError("a request that is not a message")
        if len(fds) != 3:
            raise ValueError(f"{len(fds)} descriptors instead of 3")
    except (OSError, ValueError, EOFError, TypeError) as e:
        print(f"bad request: {e}", flush=True)
        for fd in fds:
            os.close(fd)
        conn.close()
        return
    why = refusal(req, env, package_dir, signature)
    if why:
        for fd in fds:
            os.close(fd)
        conn.sendall(_encode({"refused": why}))
        conn.close()
        return
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        _run_child(req, fds, conn, listener, sel)
    try:
        os.setpgid(pid, pid)  # also done by the child; whichever runs first
    except OSError:
        pass
    for fd in fds:
        os.close(fd)
    conn.settimeout(None)
    conn.sendall(_encode({"accepted": pid}))
    children[pid] = {"conn": conn, "killed_at": None}
    sel.register(conn, selectors.EVENT_READ, data=pid)


def _run_child(req, fds, conn, listener, sel) -> None:
    import signal
    import tempfile

    global _IN_CHILD
    code = 1
    try:
        os.setpgid(0, 0)
        for key in list(sel.get_map().values()):
            key.fileobj.close()
        sel.close()
        listener.close()
        conn.settimeout(None)  # kept: the child tells its client its status itself, at once
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for target, fd in zip((0, 1, 2), fds):
            os.dup2(fd, target)
            os.close(fd)
        os.chdir(req["cwd"])
        os.environ.clear()
        os.environ.update(req["env"])
        sys.argv[:] = req["argv"]
        sys.path[:] = req["path"]
        tempfile.tempdir = None  # as a fresh process: from TMPDIR on first use
        _IN_CHILD = True
        import runpy

        try:
            runpy.run_path(req["script"], run_name="__main__")
            code = 0
        except SystemExit as e:
            if e.code is None:
                code = 0
            elif isinstance(e.code, int):
                code = e.code
            else:
                print(e.code, file=sys.stderr)
                code = 1
        except BaseException:
            sys.excepthook(*sys.exc_info())
            code = 1
    finally:
        try:
            import logging

            logging.shutdown()
            sys.stdout.flush()
            sys.stderr.flush()
            # told here, not when the server reaps this child: the server may be busy with one
            # of its imports for a second
            ru = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
            msg = {"status": code, "child_cpu_s": sum(r.ru_utime + r.ru_stime for r in ru),
                   **_CHILD_JOB}
            conn.sendall(_encode(msg))
        finally:
            os._exit(code)


def main(argv=None) -> None:
    """``python -c "from qrmuscle.io.warm import main; main()" SOCKET PARENT_PID`` (as
    start_server runs it; not ``-m``, which would make this module ``__main__`` and a second
    copy of it the one the scripts import)."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        raise SystemExit("usage: python -c 'from qrmuscle.io.warm import main; main()' "
                         "SOCKET PARENT_PID")
    code = 0
    try:
        serve(argv[0], int(argv[1]))
    except Exception:
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    # Its children reaped, its socket removed, its line in jobs.tsv written: the interpreter's
    # teardown of the preloaded stack (numba's LLVM, matplotlib, pandas) would take another
    # 0.5-0.7 s, which Snakemake's onsuccess waits for at the end of every run.
    os._exit(code)
