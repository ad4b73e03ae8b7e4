"""Building blocks the rule scripts call: objects from config subsets and parameter rows."""

from __future__ import annotations

from .quick_release import Geometry, Muscle, Solver
from ..physics.theory import derive_pde_parameters


def parameters_row(name, muscle_cfg) -> dict:
    """The parameters.parquet row of one muscle: Hill constants and Eqs. 11-12."""
    R, D = derive_pde_parameters(
        muscle_cfg["F_max_N"], muscle_cfg["hill_A_N"], muscle_cfg["hill_B_m_s"],
        muscle_cfg["kappa_v"],
    )
    return {
        "muscle": name,
        "F_max_N": float(muscle_cfg["F_max_N"]),
        "hill_A_N": float(muscle_cfg["hill_A_N"]),
        "hill_B_m_s": float(muscle_cfg["hill_B_m_s"]),
        "kappa_v": float(muscle_cfg["kappa_v"]),
        "R_PDE": R,
        "D_PDE_max_N_s_m": D,
        "k_SE_N_m": float(muscle_cfg["k_SE_N_m"]),
    }


def muscle_from_row(row, q_AE=1.0) -> Muscle:
    return Muscle(
        name=str(row["muscle"]),
        F_max_N=float(row["F_max_N"]),
        R_PDE=float(row["R_PDE"]),
        D_PDE_max_N_s_m=float(row["D_PDE_max_N_s_m"]),
        k_SE_N_m=float(row["k_SE_N_m"]),
        q_AE=float(q_AE),
    )


def geometry_from(model_cfg) -> Geometry:
    return Geometry(
        l_CE_hold_m=float(model_cfg["l_CE_hold_m"]),
        l_SE0_m=float(model_cfg["l_SE0_m"]),
        initial_slack_m=float(model_cfg["initial_slack_m"]),
    )


def solver_from(solver_cfg) -> Solver:
    return Solver(
        rtol=float(solver_cfg["rtol"]),
        atol=float(solver_cfg["atol"]),
        max_steps=int(solver_cfg.get("max_steps", Solver.max_steps)),
        stiff_steps=int(solver_cfg.get("stiff_steps", Solver.stiff_steps)),
    )
