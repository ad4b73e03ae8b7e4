"""The experiments the model is put through: isometric pre-phase, release, QR_F and QR_M
(one module per protocol family), and the objects a rule builds from its config subset.

Modules and their public names:

* quick_release: Muscle, Geometry, Solver, simulate_qrf, simulate_qrm, isometric_prephase,
                 simulate_spring_mass, qrf_forces_N, SimulationError
* build: parameters_row, muscle_from_row, geometry_from, solver_from
* lever: Options, Inputs, simulate (the CE on a lever: MTC length and stimulation in, SE force
         out; SE, force-length, PE, activation, damper and eccentric choices), the element
         laws (se_force_N, force_length, active_state, ce_velocity_m_s, ...), FIT_NAMES
"""

# The modules (nothing is imported here, so the package stays light to import).
__all__ = ["quick_release", "build", "lever"]
