"""What each rule script imports before its work: its top-level imports, timed in a fresh
interpreter, and which heavy modules they pull in.

    python tools/import_cost.py [--repeats N] [script.py ...]

For every script of workflow/scripts (or the ones named) it takes the module-level ``import``
and ``from ... import`` statements (the work starts after them), runs them in a new
``python -X importtime`` process ``--repeats`` times and prints the best wall time of the whole
process, the import time Python reports (sum of the top-level entries), and which of the heavy
modules (matplotlib, scipy, scipy.signal, lmfit, numba, pint, snakemake) ended up in
``sys.modules``.  The first row is the floor: ``import qrmuscle.io.smk`` and
``qrmuscle.io.artefacts`` (what every script imports), and ``pass`` (the bare interpreter).
A measurement, not a test: on a shared machine the seconds move with the load.
"""

from __future__ import annotations

import argparse
import ast
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("matplotlib", "scipy", "scipy.signal", "scipy.optimize", "lmfit", "numba", "pint",
         "snakemake")


def top_imports(path: Path) -> str:
    tree = ast.parse(path.read_text())
    return "\n".join(ast.unparse(n) for n in tree.body
                     if isinstance(n, (ast.Import, ast.ImportFrom)))


def measure(code: str, repeats: int):
    probe = code + "\nimport sys\nprint('HEAVY', ' '.join(m for m in %r if m in sys.modules))" % (
        HEAVY,)
    best, imp, heavy = float("inf"), float("inf"), ""
    for _ in range(repeats):
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-X", "importtime", "-c", probe], cwd=REPO,
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode:
            raise SystemExit(p.stderr[-2000:])
        total = 0
        for line in p.stderr.splitlines():  # "import time: self | cumulative | name"
            parts = line.split("|")
            if len(parts) == 3 and parts[2].startswith(" ") and not parts[2].startswith("  "):
                try:
                    total += int(parts[1])
                except ValueError:
                    pass
        heavy = p.stdout.split("HEAVY", 1)[1].strip()
        best, imp = min(best, wall), min(imp, total / 1e6)
    return best, imp, heavy


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scripts", nargs="*")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    scripts = [Path(s) for s in a.scripts] or sorted((REPO / "workflow" / "scripts").glob("*.py"))
    rows = [("(bare interpreter)", "pass"),
            ("(floor: io.smk + io.artefacts)",
             "import qrmuscle.io.smk\nimport qrmuscle.io.artefacts")]
    rows += [(s.name, top_imports(s)) for s in scripts]
    print("| script | wall s (best) | imports s | heavy modules loaded |")
    print("| --- | --- | --- | --- |")
    for name, code in rows:
        wall, imp, heavy = measure(code, a.repeats)
        print(f"| {name} | {wall:.2f} | {imp:.2f} | {heavy or '-'} |", flush=True)


if __name__ == "__main__":
    main()
