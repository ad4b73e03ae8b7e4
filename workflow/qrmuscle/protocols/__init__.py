"""The experiments the model is put through: isometric pre-phase, release, QR_F and QR_M
(one module per protocol family), and the objects a rule builds from its config subset.

Modules and their public names:

* quick_release: Muscle, Geometry, Solver, simulate_qrf, simulate_qrm, isometric_prephase,
                 simulate_spring_mass, qrf_forces_N, SimulationError
* build: parameters_row, muscle_from_row, geometry_from, solver_from
"""

# The modules (nothing is imported here, so the package stays light to import).
__all__ = ["quick_release", "build"]
