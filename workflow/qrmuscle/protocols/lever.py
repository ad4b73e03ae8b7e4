"""The muscle-tendon complex on a lever: the paper's CE (AE || PDE, SE in series) with the
extensions a real muscle needs, driven by an imposed MTC length and a stimulation.

The lever imposes L_MTC(t) = l_CE + l_SE (the paper's y2 is the lever end, y1 = l_CE the
AE/PDE length, as everywhere in the library), the stimulation u(t) is 0 or 1, and the force out
is the SE's, F_SE(L_MTC - l_CE), which is what the load cell of a lever records.  States: l_CE (m)
and the free-calcium state gamma (dimensionless).  Per lane (one parameter set on one run)
the model integrates

    dl_CE/dt = v_CE(F_CE, q, l_CE)        F_CE = F_SE(L_MTC - l_CE) - F_PE(l_CE)
    dgamma/dt = (u (1 - gamma_0) - max(gamma, gamma_0) + gamma_0) / tau   (tau_act or tau_deact)

with, each a per-dataset choice (``Options``):

* the PDE (Eq. 5 written in Hill's constants: d_PDE(F) = D_PDE,max ((1 - R) F / F_AE,max + R)
  = (F + A) / B for kappa_v = 0, Eqs. 11-12) and the AE (F_AE = q F_max f_l(l_CE), Eq. 6 with
  the force-length factor), v_CE = (F_CE - F_AE) / d_PDE(F_CE) (Eq. 13).  ``damper``:
  ``paper`` keeps the damper's properties set (A, B constant: the paper's structure; its
  eccentric branch is the same damper, v_CE -> B as F_CE -> infinity), ``hill`` scales them as
  a Hill-type model does (A -> q A f_l above the optimum length, B -> B / (1 + exp(-22 (q -
  q_sc))); van Soest & Bobbert 1993, the peer's model: Reuvers & Kistemaker 2025);
* ``eccentric``: ``damper`` (the concentric law continued) or ``hill`` (the peer's slanted
  hyperbola: asymptote fasymp F_0 + s_as v, slope at v = 0 ``slopfac`` times the concentric);
* the SE law (``se``): ``linear`` (Eq. 16, k (l - l0)) or ``quadratic`` (k (l - l0)^2);
* the force-length factor (``force_length``): ``none`` (f_l = 1: the paper) or ``parabola``
  (1 - (l_CE / l_opt - 1)^2 / w^2 with exponential tails below 0.1, continuous in value and
  slope);
* a parallel elastic element (``pe``): ``none`` or ``quadratic`` (k_PE (l_CE - l_PE0)^2);
* activation (``activation``): ``first_order`` (q = q0 + (1 - q0) gamma) or ``hatze``
  (Hatze's calcium-length relation with the peer's fixed constants).

Integration: classic Runge-Kutta 4 on the data's own sample grid (the inputs are samples:
L_MTC linear between them, u held), ``substeps`` steps per sample.  Explicit and fixed-step
is enough: the fastest eigenvalue is (k_SE + k_PE) / d_PDE <= about 250 1/s for the rat, so
h lambda <= 0.13 at 2 kHz (tests compare it with SciPy's DOP853 at rtol 1e-10).  All lanes
run in one compiled loop (numba, cached; compiled on first use, not at import).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# The peer's fixed activation and eccentric constants (Reuvers & Kistemaker 2025,
# mp-estimator loaddata.get_muspar; the GMs1 truth uses them).
GAMMA_0 = 1e-5
Q0 = 0.005
K_CA = 8e-6
A_ACT = -7.369163055099003
B_ACT = (5.170927028993413, 0.5955111970420514, 0.0)
FASYMP = 1.5
SLOPFAC = 2.0
VFACTMIN = 0.1
FL_TAIL_FORCE = 0.1  # the parabola turns exponential below this fraction of F_max

# the model's named parameters (fitted unless fixed; lengths in m, stiffnesses in N/m or N/m^2)
FIT_NAMES = ("F_max_N", "hill_A_N", "hill_B_m_s", "k_SE_at_Fmax_N_m", "l_SE0_m", "l_CE_opt_m",
             "k_PE_N_m2", "l_PE0_m", "tau_act_s", "tau_deact_s")
FIXABLE = FIT_NAMES + ("w",)  # w: the force-length width (0.5 unless fixed otherwise)

# per-lane parameter vector of the kernel (SI)
P_NAMES = ("F_max_N", "hill_A_N", "hill_B_m_s", "k_SE", "l_SE0_m", "l_CE_opt_m", "w",
           "k_PE_N_m2", "l_PE0_m", "tau_act_s", "tau_deact_s")
NP = len(P_NAMES)

CHOICES = {
    "se": ("linear", "quadratic"),
    "force_length": ("none", "parabola"),
    "pe": ("none", "quadratic"),
    "activation": ("first_order", "hatze"),
    "damper": ("paper", "hill"),
    "eccentric": ("damper", "hill"),
}


@dataclass(frozen=True)
class Options:
    """The model's choices (``CHOICES``); the defaults are the paper's where it has one."""

    se: str = "linear"
    force_length: str = "none"
    pe: str = "none"
    activation: str = "first_order"
    damper: str = "paper"
    eccentric: str = "damper"

    def __post_init__(self):
        for k, allowed in CHOICES.items():
            if getattr(self, k) not in allowed:
                raise ValueError(f"model.{k} = {getattr(self, k)!r} is not one of {allowed}")

    def codes(self) -> np.ndarray:
        return np.array([CHOICES[k].index(getattr(self, k)) for k in CHOICES], dtype=np.int64)


# --- element laws (scalar; compiled into the kernel, callable from Python) -------------------


def se_force_N(l_SE_m, k, l_SE0_m, quadratic):
    """SE force: k (l - l0) (Eq. 16, tension positive) or k (l - l0)^2; 0 when slack."""
    e = l_SE_m - l_SE0_m
    if e <= 0.0:
        return 0.0
    return k * e * e if quadratic else k * e


def se_length_m(F_N, k, l_SE0_m, quadratic):
    """Inverse of ``se_force_N`` for F >= 0."""
    F = max(F_N, 0.0)
    return l_SE0_m + (math.sqrt(F / k) if quadratic else F / k)


def se_stiffness_N_m(F_N, k, quadratic):
    """dF_SE/dl_SE at force F: k (linear) or 2 sqrt(k F) (quadratic)."""
    return 2.0 * math.sqrt(k * max(F_N, 0.0)) if quadratic else k


def se_k_from_stiffness(k_at_F_N_m, F_N, quadratic):
    """The SE law's k that gives stiffness ``k_at_F_N_m`` at force ``F_N``."""
    return k_at_F_N_m * k_at_F_N_m / (4.0 * F_N) if quadratic else k_at_F_N_m


def pe_force_N(l_CE_m, k_PE, l_PE0_m, on):
    e = l_CE_m - l_PE0_m
    if (not on) or e <= 0.0:
        return 0.0
    return k_PE * e * e


def force_length(l_CE_m, l_opt_m, w, on):
    """f_l: 1 - (l/l_opt - 1)^2 / w^2 where >= 0.1, exponential tails below (the peer's)."""
    if not on:
        return 1.0
    lam = l_CE_m / l_opt_m
    C = -1.0 / (w * w)
    x = lam - 1.0
    x_p = math.sqrt((FL_TAIL_FORCE - 1.0) / C)
    if abs(x) <= x_p:
        return C * x * x + 1.0
    xs = -x_p if x < 0.0 else x_p
    Bt = 2.0 * C * xs / FL_TAIL_FORCE
    return FL_TAIL_FORCE * math.exp(Bt * (x - xs))


def active_state(gamma, l_CE_m, l_opt_m, hatze):
    """q from the calcium state: linear (q0 + (1 - q0) gamma) or Hatze's (the peer's, with
    its sign of the exponent: q(gamma = 1, l_opt) = 0.9929)."""
    g = max(gamma, GAMMA_0)
    if not hatze:
        return Q0 + (1.0 - Q0) * min(g, 1.0)
    lam = l_CE_m / l_opt_m
    b = B_ACT[0] + B_ACT[1] * lam + B_ACT[2] * lam * lam
    expo = A_ACT * math.log10(math.e)
    return Q0 + (1.0 - Q0) / (1.0 + (K_CA * g) ** expo * math.exp(A_ACT * b))


def gamma_rate_1_s(gamma, u, tau_act_s, tau_deact_s):
    """Calcium dynamics: relaxes to 1 with u = 1 (tau_act), to gamma_0 with u = 0 (tau_deact)."""
    g = max(gamma, GAMMA_0)
    target = u * (1.0 - GAMMA_0) + GAMMA_0
    tau = tau_act_s if u >= g else tau_deact_s
    return (target - g) / tau


_Q_SC = (math.log(1.0 / VFACTMIN - 1.0) + 22.0 * Q0) / 22.0  # the peer's b(q) midpoint


def hill_scaled_B_m_s(B_m_s, q):
    """The Hill-scaled damper's B at active state q (m/s): B / (1 + exp(-22 (q - q_sc))),
    slowed at low activation as the peer's b(q)."""
    return B_m_s / (1.0 + math.exp(-22.0 * (q - _Q_SC)))


def sloplin_m_s_N(F_max_N, A_N, B_m_s):
    """The peer's bound on dv/dF (its linear branch at very low activation), m/(s N)."""
    return VFACTMIN * B_m_s / (SLOPFAC * 0.005 * 0.0975 * (F_max_N + A_N))


def ce_velocity_m_s(F_CE_N, q, fl, fl_a, F_max_N, A_N, B_m_s, hill_damper, hill_ecc):
    """v_CE (m/s, shortening negative) at CE force F_CE (Eq. 13).

    Paper damper (Eq. 5 in Hill's constants, kappa_v = 0: d_PDE(F) = (F + A) / B, its
    properties set): v = B (F - F_0) / (F + A), F_0 = q f_l F_max the AE force (Eq. 6), for
    every F (its eccentric branch is the same damper: v -> B as F -> infinity).  Hill-scaled
    damper: A -> q A fl_a (fl_a = f_l above the optimum length, else 1), B -> B / (1 +
    exp(-22 (q - q_sc))), and the peer's linear branch where dv/dF at F_0 would exceed
    ``sloplin``.  ``hill_ecc``: for F > F_0 the peer's slanted hyperbola F(v) = p2 / (p1 + v)
    + fasymp F_0 + s_as v (slope at v = 0: 1 / slopfac of the concentric), inverted in closed
    form.  The force in the concentric denominator is floored at 0 (a CE pushed by its PE)."""
    F0 = q * fl * F_max_N
    if hill_damper:
        a_eff = q * A_N * fl_a
        b_eff = hill_scaled_B_m_s(B_m_s, q)
    else:
        a_eff, b_eff = A_N, B_m_s
    F = F_CE_N
    slope_con = b_eff / (F0 + a_eff)  # dv/dF at F_0, concentric side
    sl = sloplin_m_s_N(F_max_N, A_N, B_m_s)
    if F <= F0 or not hill_ecc:
        if hill_damper and slope_con > sl:
            return sl * (F - F0)
        return b_eff * (F - F0) / (max(F, 0.0) + a_eff)
    if slope_con > sl:
        return sl / SLOPFAC * (F - F0)
    s_as = 1.0 / sl
    Dd = s_as - SLOPFAC / slope_con
    p1 = -F0 * (FASYMP - 1.0) / Dd
    p2 = (F0 * (FASYMP - 1.0)) ** 2 / Dd
    p3 = -FASYMP * F0
    p4 = -s_as
    disc = (F * F - 2.0 * F * p1 * p4 + 2.0 * F * p3 + p1 * p1 * p4 * p4 - 2.0 * p1 * p3 * p4
            + p3 * p3 + 4.0 * p2 * p4)
    return -(F + p3 + p1 * p4 + math.sqrt(max(disc, 0.0))) / (2.0 * p4)


def concentric_force_N(v_short_m_s, F_max_N, A_N, B_m_s, hill_damper):
    """CE force (N) while shortening at ``v_short_m_s`` >= 0 at full activation (q = 1) and the
    optimum length (f_l = 1): ``ce_velocity_m_s``'s concentric branch inverted, Hill's
    hyperbola F = (b F_max - A v) / (b + v) (Eq. 7 at kappa_v = 0), b = B for the paper's
    damper and B / (1 + exp(-22 (1 - q_sc))) for the Hill-scaled one.  (The peer's linear
    branch never applies at q = 1: it takes over where the hyperbola's dv/dF at F_max,
    b / (F_max + A) <= B / (F_max + A), exceeds ``sloplin`` = VFACTMIN / (SLOPFAC 0.005 0.0975)
    B / (F_max + A) = 103 B / (F_max + A).)  Elementwise over numpy arrays."""
    v = np.asarray(v_short_m_s, dtype=float)
    b = full_activation_B_m_s(B_m_s, hill_damper)
    return (b * F_max_N - A_N * v) / (b + v)


def full_activation_B_m_s(B_m_s, hill_damper):
    """Hill's B at q = 1 (m/s): B for the paper's damper, ``hill_scaled_B_m_s`` at q = 1 for
    the Hill-scaled one (``ce_velocity_m_s``'s b_eff)."""
    return hill_scaled_B_m_s(B_m_s, 1.0) if hill_damper else B_m_s


# --- the lane kernel ------------------------------------------------------------------------


def _derivs(lce, gam, L, u, P, codes, out):
    """d(l_CE, gamma)/dt into ``out``; returns F_SE."""
    quad = codes[0] == 1
    F_SE = se_force_N(L - lce, P[3], P[4], quad)
    F_PE = pe_force_N(lce, P[7], P[8], codes[2] == 1)
    fl = force_length(lce, P[5], P[6], codes[1] == 1)
    q = active_state(gam, lce, P[5], codes[3] == 1)
    fl_a = fl if lce > P[5] else 1.0
    out[0] = ce_velocity_m_s(F_SE - F_PE, q, fl, fl_a, P[0], P[1], P[2], codes[4] == 1,
                             codes[5] == 1)
    out[1] = gamma_rate_1_s(gam, u, P[9], P[10])
    return F_SE


def equilibrium_l_CE_m(L_m, gamma, P, codes):
    """l_CE of the isometric equilibrium (v_CE = 0) at MTC length L and calcium state gamma:
    F_SE(L - l) = F_PE(l) + q f_l(l) F_max, by bisection on l in (L - l_SE0 - span, L - l_SE0)
    (the SE is slack at the upper end, so the residual is <= 0 there)."""
    quad = codes[0] == 1
    hi = L_m - P[4]
    span = 0.5 * L_m
    lo = hi - span
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        F_SE = se_force_N(L_m - mid, P[3], P[4], quad)
        F_PE = pe_force_N(mid, P[7], P[8], codes[2] == 1)
        fl = force_length(mid, P[5], P[6], codes[1] == 1)
        q = active_state(gamma, mid, P[5], codes[3] == 1)
        if F_SE - F_PE - q * fl * P[0] > 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-13 * L_m:
            break
    return 0.5 * (lo + hi)


def _lanes(P, codes, run_of_lane, L, u, dt_run, i0, i1, lce0, gam0, substeps, F_out,
           lce_out):
    """RK4 over each lane's samples i0..i1 (inclusive) of its run, ``substeps`` steps per
    sample interval (L linear within it, u held); F_SE and l_CE at every sample into the
    outputs.  lce0 NaN: start from the isometric equilibrium at gam0."""
    k1 = np.empty(2)
    k2 = np.empty(2)
    k3 = np.empty(2)
    k4 = np.empty(2)
    quad = codes[0] == 1
    for lane in range(P.shape[0]):
        r = run_of_lane[lane]
        p = P[lane]
        a, b = i0[lane], i1[lane]
        g = gam0[lane]
        x = lce0[lane]
        if not (x == x):  # NaN: the isometric equilibrium
            x = equilibrium_l_CE_m(L[r, a], g, p, codes)
        F_out[lane, a] = se_force_N(L[r, a] - x, p[3], p[4], quad)
        lce_out[lane, a] = x
        hs = dt_run[r] / substeps
        for i in range(a, b):
            dL = (L[r, i + 1] - L[r, i]) / substeps
            ui = u[r, i]
            for s in range(substeps):
                La = L[r, i] + dL * s
                _derivs(x, g, La, ui, p, codes, k1)
                _derivs(x + 0.5 * hs * k1[0], g + 0.5 * hs * k1[1], La + 0.5 * dL, ui, p,
                        codes, k2)
                _derivs(x + 0.5 * hs * k2[0], g + 0.5 * hs * k2[1], La + 0.5 * dL, ui, p,
                        codes, k3)
                _derivs(x + hs * k3[0], g + hs * k3[1], La + dL, ui, p, codes, k4)
                x += hs / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
                g += hs / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            F_out[lane, i + 1] = se_force_N(L[r, i + 1] - x, p[3], p[4], quad)
            lce_out[lane, i + 1] = x


_compiled = {}
_LAWS = ("se_force_N", "pe_force_N", "force_length", "active_state", "gamma_rate_1_s",
         "sloplin_m_s_N", "hill_scaled_B_m_s", "ce_velocity_m_s", "_derivs",
         "equilibrium_l_CE_m")


def _kernel():
    """The compiled lane loop (numba, cached on disk; compiled on first use in a process)."""
    if "lanes" not in _compiled:
        from numba import njit

        # error_model numpy: a division by zero in a wild trial step gives inf/NaN (a huge
        # residual in the fit), not an exception
        jit = njit(cache=True, fastmath=False, error_model="numpy")
        law = njit(cache=True, fastmath=False, error_model="numpy", inline="always")
        g = globals()
        py = {name: g[name] for name in _LAWS}
        for name in _LAWS:
            g[name] = law(g[name])
        _compiled["lanes"] = jit(_lanes)
        _compiled["python"] = py
    return _compiled["lanes"]


@dataclass
class Inputs:
    """The runs' inputs on their own sample grids, padded to one width: L (m) and u (0/1)
    per run, the sample interval of each run, and the number of samples of each."""

    L_m: np.ndarray  # (n_runs, n_max)
    u: np.ndarray  # (n_runs, n_max)
    dt_s: np.ndarray  # (n_runs,)
    n: np.ndarray  # (n_runs,)

    @classmethod
    def from_runs(cls, lengths, stims, dts):
        n = np.array([len(x) for x in lengths], dtype=np.int64)
        width = int(n.max())
        L = np.zeros((len(lengths), width))
        u = np.zeros((len(lengths), width))
        for j, (x, s) in enumerate(zip(lengths, stims)):
            L[j, : len(x)] = x
            L[j, len(x):] = x[-1]
            u[j, : len(s)] = s
        return cls(L, u, np.asarray(dts, dtype=float), n)


def simulate(P, options: Options, inputs: Inputs, run_of_lane, i0, i1, lce0=None,
             gam0=None, substeps=1):
    """F_SE (N) and l_CE (m) of every lane at its run's samples i0..i1 (NaN elsewhere).

    P: (n_lanes, NP) kernel parameters (``P_NAMES``; k_SE in the SE law's own unit);
    run_of_lane, i0, i1: per lane; lce0: per-lane initial l_CE (NaN or None: the isometric
    equilibrium at gam0), gam0: per-lane initial calcium state (None: GAMMA_0, passive)."""
    P = np.ascontiguousarray(np.atleast_2d(P), dtype=float)
    m = P.shape[0]
    run_of_lane = np.ascontiguousarray(np.broadcast_to(run_of_lane, (m,)), dtype=np.int64)
    i0 = np.ascontiguousarray(np.broadcast_to(i0, (m,)), dtype=np.int64)
    i1 = np.ascontiguousarray(np.broadcast_to(i1, (m,)), dtype=np.int64)
    lce0 = np.full(m, np.nan) if lce0 is None else np.ascontiguousarray(
        np.broadcast_to(lce0, (m,)), dtype=float)
    gam0 = np.full(m, GAMMA_0) if gam0 is None else np.ascontiguousarray(
        np.broadcast_to(gam0, (m,)), dtype=float)
    if np.any(i1 >= inputs.n[run_of_lane]) or np.any(i0 < 0) or np.any(i1 <= i0):
        raise ValueError("lever simulation: a lane's sample window lies outside its run")
    F = np.full((m, inputs.L_m.shape[1]), np.nan)
    lce = np.full_like(F, np.nan)
    _kernel()(P, options.codes(), run_of_lane, inputs.L_m, inputs.u, inputs.dt_s, i0, i1,
              lce0, gam0, int(substeps), F, lce)
    return F, lce
