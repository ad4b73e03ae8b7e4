"""Emulated hardware-in-the-loop rig of the paper (Sect. 2.4, Fig. 2), time-stepped.

Not an idealised model with noise on top: the rig's parts and signals, so that its known
imperfections arise for the reasons the paper names.

* Controller: a discrete loop at ``control_rate_Hz`` (1 kHz) with zero-order hold.  It computes
  the AE + PDE force law (Eqs. 4-6) from its *own sensor readings only*: the quantised motor
  encoder position (differentiated, first-order low-pass filtered) and the noisy, quantised
  load cell force.  It never sees the true state.
* Actuator: the commanded rope force F_cmd = T_cmd / r_disk (the paper's "r_disk * T_Motor" is
  dimensionally wrong, SPEC section 1) is followed through the current controller, a
  first-order lag of bandwidth ``current_bandwidth_Hz``; the motor's rotor and disc inertia
  appear at the rope as the mass J / r_disk^2; Coulomb and viscous friction of motor and
  bearings act on it.  The rope pulls only (F_cmd >= 0).
* Plant: the SE spring (Eq. 16, plus a small serial damping); on the load side the carriage
  (load cell, encoder read head, fixtures) as a mass with guide friction, the steel wire as a
  stiff spring-damper that can only pull, and either the weight over the wheel at the table's
  end (QR_M, with the wheel's inertia and bearing friction) or the second, force-controlled
  motor (QR_F: its own force lag, inertia and viscous loss).  The electromagnet holds the
  carriage until it lets go, a little after the release command (delay with jitter).
* Sensors sampled at the controller rate: motor encoder (``encoder_counts_per_rev`` counts per
  revolution: 5000 pulses x 4 quadrature edges) -> y1 = y1_start - r_disk * phi, linear encoder
  (5 um) -> y2, load cell (noise, ADC quantisation) -> F_CE.  (The paper writes
  y1 = 2 r_disk phi; a rope coiled on a disc of radius r moves r * phi, which we use.)
* Integration: the smooth forces (springs, dampers, viscous losses, the motors) are integrated
  with classical RK4 at ``substeps`` steps per controller period; the two first-order lags are
  integrated exactly (their inputs are held constant over a period).  Coulomb friction is applied
  after each substep as a velocity-level impulse bounded by F_c * h (the time-stepping scheme of
  Moreau / Stewart-Trinkle): a node whose speed it can cancel sticks, so static friction holds
  a node instead of letting it creep.  Everything is vectorised across runs.

Per-run variation comes only from a seeded numpy Generator: sensor noise, friction scatter and
the magnet's release jitter.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .model import ae_force_N, pde_damping_N_s_m
from .theory import G_M_S2


@dataclass(frozen=True)
class Rig:
    """Every emulator parameter, SI units (config key ``hw.rig``; see config.yaml for sources)."""

    control_rate_Hz: float = 1000.0
    velocity_filter_Hz: float = 100.0
    r_disk_m: float = 0.006
    current_bandwidth_Hz: float = 1000.0
    motor_inertia_kg_m2: float = 8.5e-6
    motor_coulomb_N: float = 0.0
    motor_viscous_N_s_m: float = 0.0
    motor_force_max_N: float = 80.0
    se_damping_N_s_m: float = 0.0
    carriage_mass_kg: float = 0.05
    carriage_coulomb_N: float = 0.0
    wire_stiffness_N_m: float = 2.0e4
    wire_damping_N_s_m: float = 0.0
    wheel_mass_kg: float = 0.0
    wheel_friction_coefficient: float = 0.0
    motor2_mass_kg: float = 0.24
    motor2_viscous_N_s_m: float = 0.0
    motor2_bandwidth_Hz: float = 1000.0
    magnet_delay_s: float = 0.0
    magnet_jitter_s: float = 0.0
    encoder_counts_per_rev: int = 20000
    linear_encoder_resolution_m: float = 5e-6
    loadcell_noise_N: float = 0.0
    loadcell_resolution_N: float = 0.0
    friction_variation: float = 0.0
    substeps: int = 4

    @classmethod
    def from_config(cls, cfg: dict) -> "Rig":
        """From a ``{name: {value, unit, source}}`` or ``{name: value}`` mapping."""
        names = {f.name for f in fields(cls)}
        kw = {}
        for k, v in cfg.items():
            if k not in names:
                raise KeyError(f"unknown rig parameter {k!r}")
            kw[k] = v["value"] if isinstance(v, dict) else v
        return cls(**kw)

    @property
    def encoder_step_m(self) -> float:
        """y1 quantum: one encoder count of rope, 2 pi r / counts."""
        return 2.0 * np.pi * self.r_disk_m / self.encoder_counts_per_rev

    @property
    def motor_mass_kg(self) -> float:
        """Rotor and disc inertia seen at the rope: J / r^2."""
        return self.motor_inertia_kg_m2 / self.r_disk_m**2


@dataclass
class Recording:
    """What the rig records, one row per run and one column per sample."""

    time_s: np.ndarray  # (k,) from the release command
    y1_m: np.ndarray  # (n, k) motor encoder
    y2_m: np.ndarray  # (n, k) linear encoder
    force_N: np.ndarray  # (n, k) load cell
    release_s: np.ndarray  # (n,) when the magnet actually let go (not visible to extraction)
    true_y2_m: np.ndarray  # (n, k) for tests of the sensors only
    true_force_N: np.ndarray  # (n, k)


def _coulomb_impulse(v, coulomb_N, mass_kg, h):
    """Velocity after a Coulomb friction impulse of at most F_c h: stops (sticks) or slows."""
    dv = coulomb_N * h / mass_kg
    return np.where(np.abs(v) <= dv, 0.0, v - np.sign(v) * dv)


def emulate(muscle, geometry, rig: Rig, load_kind, load, t_release_s, t_after_s, rng):
    """Run the rig for n conditions at once and return its 1 kHz recordings.

    load_kind: "qrf" (``load`` = F_ext_N per run, second motor) or "qrm" (``load`` =
    mass_kg per run, weight over the wheel).  Time runs from -t_release_s (SE slack, q_AE = 1)
    to t_after_s after the release command.
    """
    load = np.asarray(load, dtype=float)
    n = load.size
    f_c = rig.control_rate_Hz
    dt = 1.0 / f_c
    n_ticks = int(round((t_release_s + t_after_s) * f_c)) + 1
    time = np.round(-t_release_s + dt * np.arange(n_ticks), 9)
    h = dt / rig.substeps

    # per-run variation (seeded): friction scatter, magnet release, sensor noise
    def scatter(x):  # x: a scalar or one value per run (design studies)
        if rig.friction_variation <= 0 or np.all(np.asarray(x) == 0):
            return np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()
        return x * np.clip(1.0 + rig.friction_variation * rng.standard_normal(n), 0.0, None)

    Fc1, c1 = scatter(rig.motor_coulomb_N), scatter(rig.motor_viscous_N_s_m)
    Fc2 = scatter(rig.carriage_coulomb_N)
    release = np.maximum(0.0, rig.magnet_delay_s + rig.magnet_jitter_s * rng.standard_normal(n))
    noise = rig.loadcell_noise_N * rng.standard_normal((n, n_ticks))

    m1 = rig.motor_mass_kg
    m2 = rig.carriage_mass_kg
    k, l0 = muscle.k_SE_N_m, geometry.l_SE0_m
    c_se, kw, cw = rig.se_damping_N_s_m, rig.wire_stiffness_N_m, rig.wire_damping_N_s_m
    if load_kind == "qrm":
        m3 = load + rig.wheel_mass_kg
        F3_const = load * G_M_S2
        # bearing friction and rope bending at the wheel grow with the rope load ~ M g
        Fc3 = scatter(rig.wheel_friction_coefficient) * load * G_M_S2
        c3 = np.zeros(n)
    elif load_kind == "qrf":
        m3 = np.full(n, rig.motor2_mass_kg)
        F3_const = None
        Fc3 = np.zeros(n)
        c3 = scatter(rig.motor2_viscous_N_s_m)
    else:
        raise ValueError(f"unknown load kind {load_kind!r}")
    tau_i = 1.0 / (2.0 * np.pi * rig.current_bandwidth_Hz)
    tau_2 = 1.0 / (2.0 * np.pi * rig.motor2_bandwidth_Hz)
    F_AE = ae_force_N(muscle.q_AE, muscle.F_max_N)  # Eq. 6

    # initial state: SE slack, motor at rest, the load hanging on the stretched wire
    y1 = np.full(n, geometry.l_CE_hold_m - l0 + geometry.initial_slack_m)
    y1_start = y1.copy()
    v1 = np.zeros(n)
    y2 = np.full(n, geometry.l_CE_hold_m)
    v2 = np.zeros(n)
    l_w0 = 0.5  # wire rest length (m); only offsets y3
    F3_initial = F3_const if F3_const is not None else load
    y3 = y2 + l_w0 + F3_initial / kw
    v3 = np.zeros(n)
    T = np.zeros(n)  # rope force of motor 1 (N)
    Fe = load.copy() if load_kind == "qrf" else np.zeros(n)  # motor 2 force, settled

    q1, q2, qF = rig.encoder_step_m, rig.linear_encoder_resolution_m, rig.loadcell_resolution_N
    rec_y1 = np.empty((n, n_ticks))
    rec_y2 = np.empty((n, n_ticks))
    rec_F = np.empty((n, n_ticks))
    true_y2 = np.empty((n, n_ticks))
    true_F = np.empty((n, n_ticks))

    def se_force(y1, v1, y2, v2):
        ext = y2 - y1 - l0
        taut = ext > 0
        return np.where(taut, np.maximum(0.0, k * ext + c_se * (v2 - v1)), 0.0)  # Eq. 16 + damping

    def accelerations(t, y1, v1, y2, v2, y3, v3, T, Fe, held):
        F_se = se_force(y1, v1, y2, v2)
        a1 = (F_se - T - c1 * v1) / m1
        stretch = y3 - y2 - l_w0
        F_w = np.where(stretch > 0, np.maximum(0.0, kw * stretch + cw * (v3 - v2)), 0.0)
        a2 = (F_w - F_se) / m2
        F3 = F3_const if F3_const is not None else Fe
        a3 = (F3 - F_w - c3 * v3) / m3
        a2 = np.where(held, 0.0, a2)
        a3 = np.where(held, 0.0, a3)
        return a1, a2, a3

    y1m_prev = None
    v_f = np.zeros(n)
    alpha = 1.0 - np.exp(-2.0 * np.pi * rig.velocity_filter_Hz * dt)
    for i in range(n_ticks):
        t = time[i]
        # --- sensors (sampled at the start of the period) ---
        F_true = se_force(y1, v1, y2, v2)
        y1m = y1_start - q1 * np.floor((y1_start - y1) / q1 + 1e-9)
        y2m = q2 * np.floor(y2 / q2 + 1e-9)
        Fm = F_true + noise[:, i]
        if qF > 0:
            Fm = qF * np.round(Fm / qF)
        rec_y1[:, i], rec_y2[:, i], rec_F[:, i] = y1m, y2m, Fm
        true_y2[:, i], true_F[:, i] = y2, F_true
        if i == n_ticks - 1:
            break
        # --- controller: AE + PDE force law from its own readings (Eqs. 4-6) ---
        v_raw = np.zeros(n) if y1m_prev is None else (y1m - y1m_prev) / dt
        y1m_prev = y1m
        v_f = v_f + alpha * (v_raw - v_f)
        d = pde_damping_N_s_m(Fm, muscle.F_max_N, muscle.D_PDE_max_N_s_m, muscle.R_PDE)  # Eq. 5
        d = np.maximum(d, 0.05 * muscle.R_PDE * muscle.D_PDE_max_N_s_m)
        F_cmd = np.clip(F_AE + d * v_f, 0.0, rig.motor_force_max_N)  # Eqs. 1, 4, 6
        # --- plant over one period: RK4 substeps, lags exact (inputs held, ZOH) ---
        for s in range(rig.substeps):
            ts = t + s * h
            held = ts < release

            def lag(x0, target, tau, dtau):
                return target + (x0 - target) * np.exp(-dtau / tau)

            T_mid, T_end = lag(T, F_cmd, tau_i, 0.5 * h), lag(T, F_cmd, tau_i, h)
            Fe_mid = lag(Fe, load, tau_2, 0.5 * h) if load_kind == "qrf" else Fe
            Fe_end = lag(Fe, load, tau_2, h) if load_kind == "qrf" else Fe
            st = (y1, v1, y2, v2, y3, v3)
            k1 = _derivs(accelerations, ts, st, T, Fe, held)
            k2 = _derivs(accelerations, ts + 0.5 * h, _add(st, k1, 0.5 * h), T_mid, Fe_mid, held)
            k3 = _derivs(accelerations, ts + 0.5 * h, _add(st, k2, 0.5 * h), T_mid, Fe_mid, held)
            k4 = _derivs(accelerations, ts + h, _add(st, k3, h), T_end, Fe_end, held)
            y1, v1, y2, v2, y3, v3 = (
                x + h / 6.0 * (a + 2.0 * b + 2.0 * c + e)
                for x, a, b, c, e in zip(st, k1, k2, k3, k4)
            )
            # Coulomb friction: bounded impulse per substep (stick or slip)
            v1n = _coulomb_impulse(v1, Fc1, m1, h)
            v2n = np.where(held, 0.0, _coulomb_impulse(v2, Fc2, m2, h))
            v3n = np.where(held, 0.0, _coulomb_impulse(v3, Fc3, m3, h))
            y1, y2, y3 = y1 + (v1n - v1) * h, y2 + (v2n - v2) * h, y3 + (v3n - v3) * h
            v1, v2, v3 = v1n, v2n, v3n
            T, Fe = T_end, Fe_end
    return Recording(time, rec_y1, rec_y2, rec_F, release, true_y2, true_F)


def _add(st, ks, f):
    return tuple(x + f * dx for x, dx in zip(st, ks))


def _derivs(acc, t, st, T, Fe, held):
    y1, v1, y2, v2, y3, v3 = st
    a1, a2, a3 = acc(t, y1, v1, y2, v2, y3, v3, T, Fe, held)
    return (v1, a1, np.where(held, 0.0, v2), a2, np.where(held, 0.0, v3), a3)


def _seeded_rng(seed, muscle_name, dataset):
    """A Generator for one (muscle, dataset) stream: independent of run order and of -j."""
    import hashlib

    key = int.from_bytes(hashlib.sha256(f"{muscle_name}/{dataset}".encode()).digest()[:8], "big")
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), key])))


class _StackedNormal:
    """Standard-normal draws for runs of several seeds stacked along the run axis.

    ``emulate`` asks its generator for one draw per run (shape (n,) or (n, k)); this gives
    run block j (``counts[j]`` runs) the draws of generator j, in the same order as if that
    seed were emulated alone, so stacking seeds changes no run's noise.
    """

    def __init__(self, rngs, counts):
        self.rngs, self.counts = list(rngs), [int(c) for c in counts]

    def standard_normal(self, size):
        shape = (size,) if np.isscalar(size) else tuple(size)
        return np.concatenate([g.standard_normal((c, *shape[1:]))
                               for g, c in zip(self.rngs, self.counts)], axis=0)


def recording_table(rec: Recording, condition_name, conditions, repeats, seeds=None):
    """Long table in the contract's recording schema (SPEC section 5), with ``seed`` per run
    when given."""
    n, k = rec.y1_m.shape
    run = np.repeat(np.arange(n), k)
    out = {
        "run_id": run,
        condition_name: np.repeat(np.asarray(conditions, dtype=float), k),
        "repeat": np.repeat(np.asarray(repeats, dtype=np.int64), k),
        "time_s": np.tile(rec.time_s, n),
        "y1_m": rec.y1_m.ravel(),
        "y2_m": rec.y2_m.ravel(),
        "force_N": rec.force_N.ravel(),
    }
    if seeds is not None:
        out["seed"] = np.repeat(np.asarray(seeds, dtype=np.int64), k)
    return out


def _sweep(muscle, geometry, rig, kind, name, conditions, repeats, t_release_s, t_after_s,
           seed):
    """Every condition ``repeats`` times (condition-major) for one seed or a list of seeds
    (seed-major blocks, all runs advanced together; each block's noise is its seed's alone)."""
    c = np.repeat(np.asarray(conditions, dtype=float), repeats)
    rep = np.tile(np.arange(repeats), len(conditions))
    seeds = [int(seed)] if np.isscalar(seed) else [int(x) for x in seed]
    rng = _StackedNormal([_seeded_rng(x, muscle.name, kind) for x in seeds], [c.size] * len(seeds))
    rec = emulate(muscle, geometry, rig, kind, np.tile(c, len(seeds)), t_release_s, t_after_s,
                  rng)
    table = recording_table(rec, name, np.tile(c, len(seeds)), np.tile(rep, len(seeds)),
                            None if np.isscalar(seed) else np.repeat(seeds, c.size))
    return table, rec


def qrf_sweep(muscle, geometry, rig, forces_N, repeats, t_release_s, t_after_s, seed):
    """QR_F on the rig: every force ``repeats`` times (run order: force-major); ``seed`` one
    seed, or a list (then a ``seed`` column, runs seed-major)."""
    return _sweep(muscle, geometry, rig, "qrf", "F_ext_N", forces_N, repeats, t_release_s,
                  t_after_s, seed)


def qrm_sweep(muscle, geometry, rig, masses_kg, repeats, t_release_s, t_after_s, seed):
    """QR_M on the rig: every mass ``repeats`` times (run order: mass-major); ``seed`` one
    seed, or a list (then a ``seed`` column, runs seed-major)."""
    return _sweep(muscle, geometry, rig, "qrm", "mass_kg", masses_kg, repeats, t_release_s,
                  t_after_s, seed)
