"""Python runs this module at start-up in the jobs of a warm local run: ``qrmuscle.io.warm``'s
``start_server`` puts this folder first on the jobs' ``PYTHONPATH`` (and nowhere else).

In a Snakemake script job that hands over (``hand_over(globals())``), it hands the script to
the warm server before Snakemake's preamble runs: the preamble unpickles the job object, which
imports the ``snakemake`` package, 0.1-0.15 s of CPU and of latency per job that the server's
forked child pays again anyway (it runs the script whole, preamble included).  In every other
process, and wherever the server does not take the job, it does nothing, and the script goes on
as it would have.  Either way it first runs the ``sitecustomize`` it hides on ``sys.path``, if
there is one (Debian's Python has one).  It recognises a job by where Snakemake (9.27, pinned)
writes it, ``.snakemake/scripts/``: should a later Snakemake write it elsewhere, the hook
matches nothing and the script's own ``hand_over(globals())`` hands the job over, as before.
"""

import os
import sys


def _run_shadowed() -> None:
    """Execute the sitecustomize module this one hides on sys.path, if any."""
    import importlib.machinery
    import importlib.util

    here = os.path.dirname(os.path.abspath(__file__))
    rest = [p for p in sys.path if os.path.abspath(p or os.curdir) != here]
    spec = importlib.machinery.PathFinder.find_spec("sitecustomize", rest)
    if spec is not None and spec.loader is not None:
        spec.loader.exec_module(importlib.util.module_from_spec(spec))


def _hand_over_early() -> None:
    if not os.environ.get("QRMUSCLE_WARM_SOCKET") or not sys.argv or not sys.argv[0]:
        return
    script = os.path.abspath(sys.argv[0])
    folder = os.path.dirname(script)
    # Snakemake writes a script job to .snakemake/scripts/tmp<random>.<name>.py
    if (os.path.basename(folder) != "scripts"
            or os.path.basename(os.path.dirname(folder)) != ".snakemake"):
        return
    try:
        with open(script) as f:
            if "\nhand_over(globals())" not in f.read():
                return  # a script that does not ask for the warm start runs as it is
    except OSError:
        return
    try:
        from qrmuscle.io.warm import hand_over_early
    except ImportError:  # another interpreter (a conda env's) without the library: no server's
        return
    hand_over_early(script)  # returns only when the job runs in this process after all


_run_shadowed()
_hand_over_early()
