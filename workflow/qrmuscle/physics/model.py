"""Element laws and right-hand sides of the numerical CE model (Eqs. 1-6, 13-16).

Every function is pure and works elementwise on numpy arrays, so one call advances one
condition or ten thousand.  Integration state per condition: ``y = [y1_m, u_N, v2_m_s]`` with
y1 = l_AE = l_PDE, v2 = dy2/dt (the conventions: docs/artefacts.md) and
u = k_SE * (y2 - y1 - l_SE0), the SE extension expressed in newtons (u = F_SE while the SE is
taut, u < 0 while slack).
y2 = y1 + l_SE0 + u / k_SE is reconstructed by ``lengths``.  The dynamics depend on y1 only
through u, so integrating u instead of y2 lets the solver-of-record tolerance (atol = 1e-7)
bound force errors at 1e-7 N instead of k_SE * 1e-7 m = 2.4e-4 N: the equations are the
paper's, only the coordinates are chosen for conditioning.

Parameters travel as a mapping of equally long 1-D arrays (one entry per condition):
``F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, l_SE0_m, q_AE`` and, per protocol,
``mass_kg`` (QR_M) or ``F_ext_N`` (QR_F).  ``taut`` (1.0 or 0.0) is the SE's discrete mode:
the slack kink of Eq. 16 is integrated as a hybrid system whose mode only changes at a
located event, so no step ever straddles the kink.
"""

from __future__ import annotations

import numpy as np

from .theory import G_M_S2


def se_force_N(y1_m, y2_m, k_SE_N_m, l_SE0_m):
    """Serial element force, Eq. 16 with tension positive: k * max(0, y2 - y1 - l_SE0)."""
    return k_SE_N_m * np.maximum(0.0, y2_m - y1_m - l_SE0_m)  # Eq. 16


def ae_force_N(q_AE, F_max_N):
    """Active element force, Eq. 6: F_AE = q_AE * F_AE,max."""
    return q_AE * F_max_N  # Eq. 6


def pde_damping_N_s_m(force_N, F_max_N, D_PDE_max_N_s_m, R_PDE):
    """Force-dependent damping coefficient of the PDE, Eq. 5."""
    return D_PDE_max_N_s_m * ((1.0 - R_PDE) * force_N / F_max_N + R_PDE)  # Eq. 5


def y1_rate_slope_m_s_N(force_SE_N, q_AE, F_max_N, D_PDE_max_N_s_m, R_PDE):
    """d(dy1/dt)/dF_SE, m/(s N): the derivative of Eq. 13 through Eq. 5,
    (d - (F - F_AE) D_PDE,max (1 - R) / F_max) / d^2 (= D_PDE,max / d^2 at q_AE = 1): the
    linearised PDE the QR_F load transient and the QR_M stiffness prediction share."""
    d = pde_damping_N_s_m(force_SE_N, F_max_N, D_PDE_max_N_s_m, R_PDE)
    F_AE = ae_force_N(q_AE, F_max_N)
    return (d - (force_SE_N - F_AE) * D_PDE_max_N_s_m * (1.0 - R_PDE) / F_max_N) / d**2


def y1_rate_m_s(force_SE_N, p):
    """Internal AE/PDE velocity, Eq. 13: dy1/dt = (F_SE - F_AE) / d_PDE(F_SE).

    From the force equilibrium F_SE = F_AE + F_PDE (Eq. 1) with F_PDE = d_PDE * dy1/dt (Eq. 4).
    """
    F_AE = ae_force_N(p["q_AE"], p["F_max_N"])
    d = pde_damping_N_s_m(force_SE_N, p["F_max_N"], p["D_PDE_max_N_s_m"], p["R_PDE"])
    return (force_SE_N - F_AE) / d  # Eq. 13


def se_force_state_N(y, p):
    """SE force of a batch of states ``y`` (n, 3) in the current SE mode (Eq. 16)."""
    return p["taut"] * y[:, 1]  # Eq. 16, branch chosen by mode


def se_force_exact_N(y):
    """SE force of states ``y`` (..., 3) with the kink itself, Eq. 16: max(0, u)."""
    return np.maximum(0.0, y[..., 1])  # Eq. 16


def lengths_m(y, k_SE_N_m, l_SE0_m):
    """(y1, y2) in metres from integration states (..., 3): y2 = y1 + l_SE0 + u / k_SE."""
    y1 = y[..., 0]
    return y1, y1 + l_SE0_m + y[..., 1] / k_SE_N_m


def rhs_isometric(t, y, p):
    """Isometric pre-phase: CE end held by the electromagnet (dy2/dt = 0), Eq. 13 inside."""
    F = se_force_state_N(y, p)
    dy = np.zeros_like(y)
    v1 = y1_rate_m_s(F, p)  # Eq. 13
    dy[:, 0] = v1
    dy[:, 1] = -p["k_SE_N_m"] * v1  # d/dt k(y2 - y1 - l0) with dy2/dt = 0
    return dy


def qrm_load_N(p):
    """Constant load on the CE end in QR_M: the weight m g plus an optional constant force
    ``F_load_N`` (tension positive; absent = the paper's pure inertial load, Eq. 15)."""
    mg = p["mass_kg"] * G_M_S2
    return mg + p["F_load_N"] if "F_load_N" in p else mg


def rhs_qrm(t, y, p):
    """Quick release against an inertial mass: Eq. 13 and Eq. 15 (tension positive).

    d^2 y2/dt^2 = g - F_SE/m: gravity lengthens the CE, the SE pulls the mass back.  With a
    constant extra load ``F_load_N`` (mixed loads): d^2 y2/dt^2 = g + (F_load - F_SE)/m.
    """
    F = se_force_state_N(y, p)
    dy = np.empty_like(y)
    v1 = y1_rate_m_s(F, p)  # Eq. 13
    dy[:, 0] = v1
    dy[:, 1] = p["k_SE_N_m"] * (y[:, 2] - v1)  # d/dt k(y2 - y1 - l0)
    if "F_load_N" in p:
        dy[:, 2] = G_M_S2 + (p["F_load_N"] - F) / p["mass_kg"]  # Eq. 15 + constant force
    else:
        dy[:, 2] = G_M_S2 - F / p["mass_kg"]  # Eq. 15
    return dy


def rhs_qrf(t, y, p):
    """Isotonic quick release: F_SE = F_ext, so l_SE is constant and dy2/dt = dy1/dt (Eq. 14)."""
    dy = np.zeros_like(y)
    v1 = y1_rate_m_s(p["F_ext_N"], p)  # Eq. 13 with F_SE = F_ext
    dy[:, 0] = v1
    dy[:, 1] = 0.0  # Eq. 14: dy2/dt = dy1/dt, the SE length (u = F_ext) stays constant
    dy[:, 2] = 0.0
    return dy


def qrf_velocity_m_s(y, p):
    """dy2/dt of QR_F states: equal to dy1/dt (Eq. 14)."""
    return y1_rate_m_s(p["F_ext_N"] * np.ones(y.shape[0]), p)  # Eq. 13, 14


def qrf_load_force_rate_N_s(u_N, p):
    """Load side of the simulated QR_F: the external force is a source with a first-order lag
    of time constant tau = 1 / (2 pi f_bw) (a current-controlled load motor) acting on the
    massless CE end, so F_SE = F_L and dF_SE/dt = (F_ext - F_SE) / tau."""
    tau_s = 1.0 / (2.0 * np.pi * p["load_bandwidth_Hz"])
    return (p["F_ext_N"] - u_N) / tau_s


def rhs_qrf_load(t, y, p):
    """QR_F with load dynamics: Eq. 13 with F_SE = u, the SE force following the load's lag
    (``qrf_load_force_rate_N_s``); after the transient l_SE is constant (Eq. 14)."""
    dy = np.zeros_like(y)
    dy[:, 0] = y1_rate_m_s(y[:, 1], p)  # Eq. 13
    dy[:, 1] = qrf_load_force_rate_N_s(y[:, 1], p)
    return dy


def qrf_load_velocity_m_s(y, p):
    """dy2/dt of QR_F states [y1, u, .] with load dynamics: y2 = y1 + l_SE0 + u / k_SE, so
    dy2/dt = dy1/dt + (du/dt) / k_SE (Eq. 13 and the load's lag), from the integrated u."""
    u = y[..., 1]
    return y1_rate_m_s(u, p) + qrf_load_force_rate_N_s(u, p) / p["k_SE_N_m"]


def rhs_spring_mass(t, y, p):
    """kappa_v = 1 limit: AE/PDE locked (dy1/dt = 0), the SE alone accelerates the mass (A5)."""
    F = se_force_state_N(y, p)
    dy = np.zeros_like(y)
    dy[:, 1] = p["k_SE_N_m"] * y[:, 2]
    dy[:, 2] = G_M_S2 - F / p["mass_kg"]  # Eq. A5 in the CE's coordinates
    return dy


def kappa_v(v1_m_s, v2_m_s):
    """Gearing ratio, Eq. 3: kappa_v = (dy2/dt - dy1/dt) / (dy2/dt), where |dy2/dt| > 0."""
    v1_m_s = np.asarray(v1_m_s, dtype=float)
    v2_m_s = np.asarray(v2_m_s, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = (v2_m_s - v1_m_s) / v2_m_s  # Eq. 3
    return np.where(v2_m_s != 0.0, k, np.nan)
