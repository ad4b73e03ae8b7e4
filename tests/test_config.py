"""Config validation and the agreement of the default config with the paper's constants."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from qrmuscle.config import ConfigError, check_config, muscle_masses, qrf_forces_N
from qrmuscle.reproduction import PAPER_MUSCLE, is_paper_muscle

REPO = Path(__file__).resolve().parents[1]


def default_config():
    return yaml.safe_load((REPO / "config" / "config.yaml").read_text())


def test_default_config_is_valid():
    check_config(default_config())


def test_default_muscle_and_protocol_are_the_papers():
    paper = yaml.safe_load((REPO / "data" / "paper_constants.yaml").read_text())
    cfg = default_config()
    assert cfg["muscles"]["rat_gastrocnemius"] == paper["rat_gastrocnemius"]
    printed = paper["printed_results"]
    assert cfg["t_release_s"] == printed["t_release_s"]
    assert cfg["qrf"]["force_min_N"] == printed["qrf_force_min_N"]
    assert cfg["qrf"]["steps"] == printed["qrf_steps"]
    assert cfg["qrf"]["t_eval_s"] == printed["qrf_t_eval_s"]
    assert cfg["solver"]["rtol"] == cfg["solver"]["atol"] == printed["solver_tolerance"]


def test_reproduction_knows_the_papers_muscle():
    """reproduction.PAPER_MUSCLE (which muscle the paper's numbers are targets for) is the
    muscle of data/paper_constants.yaml, and only that muscle counts as the paper's."""
    paper = yaml.safe_load((REPO / "data" / "paper_constants.yaml").read_text())
    assert PAPER_MUSCLE == paper["rat_gastrocnemius"]
    assert is_paper_muscle(paper["rat_gastrocnemius"])
    assert not is_paper_muscle({**paper["rat_gastrocnemius"], "k_SE_N_m": 2400.0})


def test_default_mass_sweep_spans_the_valid_range():
    cfg = default_config()
    F = cfg["muscles"]["rat_gastrocnemius"]["F_max_N"]
    w = [m * 9.81 for m in muscle_masses(cfg, "rat_gastrocnemius")]
    assert len(w) >= 20 and max(w) < F
    assert min(w) < 0.05 * F and max(w) > 0.85 * F


def test_qrf_forces_are_19_steps_below_F_max():
    f = qrf_forces_N(13.39, 0.2, 19)
    assert f.size == 19 and f[0] == 0.2 and f[-1] < 13.39
    assert f[1] - f[0] == pytest.approx((13.39 - 0.2) / 19)


@pytest.mark.parametrize(
    "path, value, message",
    [
        (("muscles", "rat_gastrocnemius", "F_max_N"), 0.0, "F_max_N"),
        (("muscles", "rat_gastrocnemius", "F_max_N"), "big", "F_max_N"),
        (("muscles", "rat_gastrocnemius", "hill_A_N"), -2.0, "hill_A_N"),
        (("muscles", "rat_gastrocnemius", "hill_B_m_s"), 0.0, "hill_B_m_s"),
        (("muscles", "rat_gastrocnemius", "kappa_v"), -0.1, "kappa_v"),
        (("muscles", "rat_gastrocnemius", "kappa_v"), 1.0, "kappa_v"),
        (("muscles", "rat_gastrocnemius", "k_SE_N_m"), 0.0, "k_SE_N_m"),
        (("qrf", "steps"), 0, "qrf.steps"),
        (("qrf", "repeats"), 2.5, "qrf.repeats"),
        (("qrf", "force_min_N"), 13.39, "force_min_N = 13.39 must be below"),
        (("solver", "rtol"), 0.0, "solver.rtol"),
        (("solver", "atol"), -1e-7, "solver.atol"),
        (("qrm", "weight_fractions"), [0.1, 0.0], "qrm.weight_fractions.1"),
        (("qrm", "weight_fractions"), [0.1, 1.0], "qrm.weight_fractions.1"),
        (("muscles", "rat_gastrocnemius", "masses_kg"), [0.1, 1.5],
         "mass 1.5 kg of muscle 'rat_gastrocnemius'"),
    ],
)
def test_bad_values_are_refused_naming_key_and_bound(path, value, message):
    cfg = default_config()
    node = cfg
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    with pytest.raises(ConfigError) as e:
        check_config(cfg)
    assert message in str(e.value)


def test_bad_muscle_name_is_refused():
    cfg = default_config()
    cfg["muscles"]["rat-gastro"] = cfg["muscles"]["rat_gastrocnemius"]
    with pytest.raises(ConfigError, match="rat-gastro"):
        check_config(cfg)


def test_typo_gets_the_nearest_valid_key():
    cfg = default_config()
    cfg["solver"]["rtoll"] = 1e-7
    with pytest.raises(ConfigError, match=r"unknown config key 'solver.rtoll'; did you mean 'solver.rtol'"):
        check_config(cfg)
