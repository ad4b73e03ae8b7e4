"""Run the real Snakemake workflow in a temporary working directory."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "tests" / "configs" / "tiny.yaml"
SNAKEMAKE = Path(sys.executable).with_name("snakemake")


def make_workdir(path: Path, config: dict | None = None) -> Path:
    """A working directory holding config/config.yaml (default: the tiny config)."""
    (path / "config").mkdir(parents=True, exist_ok=True)
    config = tiny_config() if config is None else config
    (path / "config" / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def default_config() -> dict:
    return yaml.safe_load((REPO / "config" / "config.yaml").read_text())


def tiny_config() -> dict:
    """The default config with the tiny overrides (its muscles replace the default's)."""
    over = yaml.safe_load(TINY.read_text())
    cfg = _merge(default_config(), over)
    cfg["muscles"] = over["muscles"]
    return cfg


def snakemake(workdir: Path, *args, check=True, timeout=600, repo: Path = REPO,
              env: dict | None = None) -> subprocess.CompletedProcess:
    """Run the Snakefile of ``repo`` (default: this checkout) in ``workdir``."""
    cmd = [str(SNAKEMAKE), "--snakefile", str(repo / "Snakefile"), "--directory", str(workdir),
           *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}")
    return r


def planned_jobs(output: str) -> dict:
    """Job counts from Snakemake's 'Job stats' table (dry run or real run)."""
    jobs = {}
    m = re.search(r"Job stats:\n(.*?)\n\n", output, re.S)
    if not m:
        return jobs
    for line in m.group(1).splitlines()[2:]:
        parts = line.split()
        if len(parts) == 2 and parts[1].isdigit() and parts[0] != "total":
            jobs[parts[0]] = int(parts[1])
    return jobs
