"""Batched DOPRI5 (qrmuscle.numerics.integrate) on QR_M conditions and its edge cases.

References: SciPy's DOP853 at rtol = atol = 1e-12, restarted at every located SE switch
(independent of the code under test), and the same lane integrated alone (per-lane step
control: a lane's step sequence must not depend on its neighbours).  Muscle: the paper's rat
gastrocnemius (Sect. 2.2, Eqs. 11-12), k_SE = 2401 N/m; solver of record rtol = atol = 1e-7.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from qrmuscle.numerics import integrate as I
from qrmuscle.physics import model, theory
from qrmuscle.protocols import quick_release as protocols
from qrmuscle.studies.benchmark import VMAX_EVENTS, release_state

F_MAX, K_SE, G = 13.39, 2401.0, theory.G_M_S2
M_LIMIT = F_MAX / G  # weight limit of Eq. 15: heavier masses are never lifted
RTOL = ATOL = 1e-7
WINDOW_S = 0.2  # holds every mass's first velocity minimum (t_vmax < 0.04 s)


@pytest.fixture(scope="module")
def y_rel(muscle, geometry):
    return release_state(muscle, geometry, 3.0)


def _reference_events(muscle, y0, mass, t_end, tol=1e-12):
    """DOP853 in the library's coordinates [y1, u, v2], each SE mode integrated on its own
    (Eq. 16 branch fixed between switches).  Returns (switch times, v-minimum times, states)."""
    F_AE, R, D, k = muscle.F_max_N, muscle.R_PDE, muscle.D_PDE_max_N_s_m, muscle.k_SE_N_m
    mg = mass * G

    def rhs(taut):
        def f(t, y):
            F = taut * y[1]
            v1 = (F - F_AE) / (D * ((1 - R) * F / F_AE + R))  # Eqs. 5, 6, 13
            return [v1, k * (y[2] - v1), G - F / mass]  # Eq. 15

        return f

    t, y, taut = 0.0, np.asarray(y0, float), 1.0
    switches, t_min, y_min = [], [], []
    while t < t_end:
        sw = lambda t_, y_, s=taut: y_[1] if s else -y_[1]  # noqa: E731
        sw.terminal, sw.direction = True, -1
        vm = lambda t_, y_, s=taut: s * y_[1] - mg  # noqa: E731
        vm.direction = -1
        s = solve_ivp(rhs(taut), (t, t_end), y, method="DOP853", rtol=tol, atol=tol,
                      events=[sw, vm])
        t_min += list(s.t_events[1])
        y_min += list(np.reshape(s.y_events[1], (-1, 3)))
        if s.status != 1:
            break
        t, y, taut = s.t_events[0][-1], s.y_events[0][-1].copy(), 1.0 - taut
        switches.append(t)
    return np.array(switches), np.array(t_min), np.reshape(np.array(y_min), (-1, 3))


def _qrm_batch(muscle, geometry, y0, masses, t_end, **kw):
    masses = np.asarray(masses, float)
    p = protocols.lane_params(muscle, geometry, masses.size, mass_kg=masses)
    return I.solve_batch(model.rhs_qrm, 0.0, np.tile(y0, (masses.size, 1)), t_end, p, RTOL, ATOL,
                         events=VMAX_EVENTS, **kw)


def _lane_events(res, i, kind):
    sel = (res.event_lane == i) & (res.event_index == kind)
    return res.event_t[sel], res.event_y[sel]


def test_random_qrm_conditions_match_dop853_events_included(muscle, geometry, y_rel):
    """Random masses (seeded) over the valid range, random windows: every SE switch and every
    velocity minimum located where DOP853 at 1e-12 puts it; v_max within 1e-6 relative."""
    rng = np.random.default_rng(20120211)
    n = 12
    masses = M_LIMIT * rng.uniform(0.02, 0.9, n)
    t_end = rng.uniform(0.05, WINDOW_S, n)
    res = _qrm_batch(muscle, geometry, y_rel, masses, t_end)
    assert np.all(res.status == I.STATUS_DONE)
    n_switch = 0
    for i in range(n):
        sw_ref, tm_ref, ym_ref = _reference_events(muscle, y_rel, masses[i], t_end[i])
        t_sw, _ = _lane_events(res, i, 0)
        t_vm, y_vm = _lane_events(res, i, 1)
        assert t_sw.size == sw_ref.size and t_vm.size == tm_ref.size >= 1
        np.testing.assert_allclose(t_sw, sw_ref, rtol=0, atol=2e-7)
        np.testing.assert_allclose(t_vm, tm_ref, rtol=0, atol=2e-7)
        # the velocity at each minimum, and v_max = the most negative one (Sect. 3.2)
        np.testing.assert_allclose(y_vm[:, 2], ym_ref[:, 2], rtol=1e-6, atol=1e-9)
        assert abs(y_vm[:, 2].min() / ym_ref[:, 2].min() - 1) <= 1e-6
        # located on the dense output: F_SE = m g there to rounding
        np.testing.assert_allclose(y_vm[:, 1], masses[i] * G, rtol=1e-13)
        n_switch += t_sw.size
    assert n_switch >= 4  # the light masses' SE goes slack and taut again in the window


def _recording_rhs(log):
    """model.rhs_qrm that logs the stage times it is called at, per lane id."""

    def rhs(t, y, p):
        for lane, ti in zip(p["lane_id"].astype(int), t):
            log.setdefault(lane, []).append(float(ti))
        return model.rhs_qrm(t, y, p)

    return rhs


def _run_logged(muscle, geometry, y0, masses, t_end, lane_ids, events=VMAX_EVENTS):
    log = {}
    masses = np.asarray(masses, float)
    p = protocols.lane_params(muscle, geometry, masses.size, mass_kg=masses, lane_id=lane_ids)
    res = I.solve_batch(_recording_rhs(log), 0.0, np.tile(y0, (masses.size, 1)), t_end, p,
                        RTOL, ATOL, events=events)
    return res, log


def test_step_rejected_in_one_lane_only(muscle, geometry, y_rel):
    """A rejection in one lane (a lane started with a far too large first step) leaves the
    other lanes' stage times - hence their step sequences - exactly as when run alone."""
    masses = np.array([0.1, 0.6, 1.2])
    t_end = np.array([0.08, 0.08, 0.08])
    ids = np.arange(3.0)
    batch, log_b = _run_logged(muscle, geometry, y_rel, masses, t_end, ids)
    assert np.all(batch.status == I.STATUS_DONE)
    rejected = np.nonzero(batch.n_rejected > 0)[0]
    clean = np.nonzero(batch.n_rejected == 0)[0]
    assert rejected.size >= 1 and clean.size >= 1  # some lanes reject, others never do
    for i in range(3):
        one = slice(i, i + 1)
        alone, log_a = _run_logged(muscle, geometry, y_rel, masses[one], t_end[one], ids[one])
        assert log_b[i] == log_a[i]  # every stage time, in order
        assert batch.n_rejected[i] == alone.n_rejected[0]
        np.testing.assert_array_equal(batch.y[i], alone.y[0])
        sel = batch.event_lane == i
        np.testing.assert_array_equal(batch.event_t[sel], alone.event_t)
        np.testing.assert_array_equal(batch.event_y[sel], alone.event_y)


def _stop_at_first_vmin():
    """v-minimum (terminal, stop) and the SE switch (terminal, restart)."""

    def on_terminal(lanes, event, t, y, params):
        sw = event == 0
        params["taut"][lanes[sw]] = 1.0 - params["taut"][lanes[sw]]
        return y, event == 1

    return I.Events(fun=VMAX_EVENTS.fun, direction=(-1, -1), terminal=(True, True),
                    on_terminal=on_terminal)


def test_lane_finishing_early_leaves_the_others_untouched(muscle, geometry, y_rel):
    """Lane 0 is stopped by a terminal event at its first velocity minimum (~7 ms); lane 1 has
    a short window; lane 2 runs on: all three bitwise as when run alone."""
    masses = np.array([0.05, 0.7, 0.3])
    ids = np.arange(3.0)
    ev = _stop_at_first_vmin()
    p = protocols.lane_params(muscle, geometry, 3, mass_kg=masses, lane_id=ids)
    p["stop_lane"] = np.array([1.0, 0.0, 0.0])

    def events_fun(t, y, p):
        g = VMAX_EVENTS.fun(t, y, p)
        g[:, 1] = np.where(p["stop_lane"] > 0, g[:, 1], 1.0)  # only lane 0 stops at v_max
        return g

    ev = I.Events(fun=events_fun, direction=ev.direction, terminal=ev.terminal,
                  on_terminal=ev.on_terminal)
    t_end = np.array([WINDOW_S, 0.01, WINDOW_S])
    log_b = {}
    batch = I.solve_batch(_recording_rhs(log_b), 0.0, np.tile(y_rel, (3, 1)), t_end, p, RTOL, ATOL,
                          events=ev)
    assert list(batch.status) == [I.STATUS_STOPPED, I.STATUS_DONE, I.STATUS_DONE]
    # lane 0 stopped at its velocity minimum: F_SE = m g, long before its window ends
    assert batch.t[0] < 0.02 and batch.y[0, 1] == pytest.approx(masses[0] * G, rel=1e-12)
    assert batch.n_steps[0] < batch.n_steps[2] and batch.n_steps[1] < batch.n_steps[2]
    for i in range(3):
        log_a = {}
        pi = {k: v[i:i + 1].copy() for k, v in p.items()}
        alone = I.solve_batch(_recording_rhs(log_a), 0.0, y_rel[None, :], t_end[i:i + 1], pi,
                              RTOL, ATOL, events=ev)
        assert log_b[i] == log_a[i]
        assert batch.t[i] == alone.t[0] and batch.status[i] == alone.status[0]
        np.testing.assert_array_equal(batch.y[i], alone.y[0])


def test_mass_near_weight_limit(muscle, geometry, y_rel):
    """m g = 0.999 F_max: the mass barely moves; v_max ~ -5e-4 m/s is still located, within
    the solver's absolute tolerance of DOP853, and F(v_max) = m g."""
    m = 0.999 * M_LIMIT
    res = _qrm_batch(muscle, geometry, y_rel, [m], WINDOW_S)
    assert res.status[0] == I.STATUS_DONE
    t_vm, y_vm = _lane_events(res, 0, 1)
    _, tm_ref, ym_ref = _reference_events(muscle, y_rel, m, WINDOW_S)
    assert t_vm.size == tm_ref.size >= 1
    v, v_ref = y_vm[:, 2].min(), ym_ref[:, 2].min()
    assert -1e-3 < v_ref < 0
    assert abs(v - v_ref) <= ATOL  # absolute: near the limit v_max -> 0 (A11-like scaling)
    # the root is shallow (F oscillates only ~0.01 N about m g): its time is as good as the
    # force error allows: |dt * dF/dt| within a few local tolerances on u = F_SE (atol +
    # rtol |u|, Eq. 16 in newtons), the first minimum (v_max) within two
    pi = {k: np.full(t_vm.size, v[0]) for k, v in protocols.lane_params(
        muscle, geometry, 1, mass_kg=[m]).items()}
    dF_dt = K_SE * (y_vm[:, 2] - model.y1_rate_m_s(y_vm[:, 1], pi))
    force_err_N = np.abs((t_vm - tm_ref) * dF_dt)
    tol_u_N = ATOL + RTOL * m * G
    assert force_err_N[0] <= 2 * tol_u_N and np.all(force_err_N <= 5 * tol_u_N)
    assert y_vm[0, 1] == pytest.approx(m * G, rel=1e-13)
    # no SE switch: the SE stays taut with F between m g and F_max
    assert not np.any(res.event_index == 0)


def test_short_slack_phase_restart_is_tracked(muscle, geometry, y_rel):
    """Light masses whose SE goes slack and taut again (short slack flights; 0.0908 kg once
    stayed slack and fell freely, see the next test): every one ends taut, at F = m g, on the
    kappa_v = 0 hyperbola."""
    from qrmuscle.studies.sweep import qrm_sweep_points

    masses = M_LIMIT * np.linspace(0.05, 0.09, 15)  # includes 0.0908 kg, the failing one
    pts = qrm_sweep_points(muscle, geometry, protocols.Solver(RTOL, ATOL), masses, 3.0, 0.01, 30.0)
    assert np.all(pts["converged"])
    np.testing.assert_allclose(pts["force_end_N"], masses * G, rtol=0.02)
    assert np.all(pts["end_rel_deviation"] <= 0.01)


def test_restart_on_the_switching_surface_still_sees_the_next_crossing():
    """A terminal handler that puts the state exactly on the switching surface (y = 0) leaves
    the new mode's event function at exactly 0.  In mode B, y = -b tau + a tau^2 / 2 dips
    below 0 for 2 b / a = 1 ms only, inside one (exact, hence long) step; its return through
    0 must still be located, at tau = 2 b / a, where the handler stops the lane."""
    a, b = 2000.0, 1.0

    def rhs(t, y, p):
        tau = t - p["t_switch"]
        return np.where(p["mode"] > 0, a * tau - b, -1.0)[:, None]

    def g(t, y, p):
        return np.where(p["mode"] > 0, -y[:, 0], y[:, 0])[:, None]

    def on_terminal(lanes, event, t, y, params):
        stop = params["mode"][lanes] > 0  # B -> A: done
        params["t_switch"][lanes] = t
        params["mode"][lanes] = 1.0 - params["mode"][lanes]
        return np.zeros_like(y), stop  # exactly on the surface

    ev = I.Events(fun=g, direction=(-1,), terminal=(True,), on_terminal=on_terminal)
    res = I.solve_batch(rhs, 0.0, [[0.25]], 1.0, {"mode": [0.0], "t_switch": [0.0]}, RTOL, ATOL,
                        events=ev)
    assert res.status[0] == I.STATUS_STOPPED
    assert res.event_t.size == 2
    assert res.event_t[0] == pytest.approx(0.25, abs=1e-12)
    assert res.event_t[1] == pytest.approx(0.25 + 2 * b / a, abs=1e-9)
    assert res.n_steps[0] < 20  # the dip was crossed by few, long steps


# (F_max, Hill A, Hill B, k_SE): the paper's rat, the zoo's mouse EDL and a human-sized muscle
# (config/muscles_zoo.yaml); the test's lightest masses go slack
FINAL_CASES = {
    "rat": (13.39, 2.68, 0.0416, 2401.0),
    "mouse_edl": (0.4, 0.1, 0.01375, 1250.0),
    "human": (6000.0, 1500.0, 0.24, 652174.0),
}


@pytest.mark.parametrize("name", sorted(FINAL_CASES))
def test_final_stop_located_after_the_loop_gives_the_same_bits(name, geometry, monkeypatch):
    """Events.final: the convergence stop of simulate_qrm is located after the loop, with
    the other crossings of its step; every output (end times and states, status, steps,
    samples with their NaN after the stop, every event record, the mode parameters) is the
    same bits as locating it in the step, for lanes that go slack, converge or hit t_max."""
    F, A, B, k = FINAL_CASES[name]
    R, D = theory.derive_pde_parameters(F, A, B, 0.0)
    mus = protocols.Muscle(name, F, R, D, k)
    masses = np.array([0.02, 0.1, 0.3, 0.6, 0.9]) * F / G
    t_peak = np.pi * np.sqrt(masses.max() / k)
    kw = dict(kappa_targets=[0.1, 0.3], convergence_tol=0.01, t_max_s=40 * t_peak,
              dt_pre_s=0.5)
    solver = protocols.Solver(1e-8, 1e-8)
    new = protocols.simulate_qrm(mus, geometry, solver, masses, 1.0, t_peak / 50, **kw)
    real_events = protocols.Events

    def without_final(**ev):
        return real_events(**{**ev, "final": None})

    monkeypatch.setattr(protocols, "Events", without_final)
    old = protocols.simulate_qrm(mus, geometry, solver, masses, 1.0, t_peak / 50, **kw)
    for f in ("t_end_s", "state_end", "samples_t", "samples_y", "event_mass_index",
              "event_kind", "event_t", "event_y"):
        np.testing.assert_array_equal(getattr(new, f), getattr(old, f), err_msg=f)
    for kname in old.params:
        np.testing.assert_array_equal(new.params[kname], old.params[kname], err_msg=kname)
    assert np.any(new.event_kind == protocols.EVENT_SE_SWITCH)  # a slack phase was crossed
    assert np.sum(new.event_kind == protocols.EVENT_CONVERGED) >= 3  # the stop was exercised
    assert np.any(np.isnan(new.samples_y[:, -1, 0]))  # samples after a stop are NaN


def test_a_final_event_whose_handler_does_not_stop_fails_the_batch():
    ev = I.Events(fun=lambda t, y, p: y[:, :1] - 0.5, direction=(-1,), terminal=(True,),
                  on_terminal=lambda lanes, e, t, y, p: (y, np.zeros(lanes.size, bool)),
                  final=(True,))
    with pytest.raises(RuntimeError, match="final"):
        I.solve_batch(lambda t, y, p: -y, 0.0, np.ones((3, 1)), 2.0, {}, 1e-8, 1e-8,
                      events=ev)
