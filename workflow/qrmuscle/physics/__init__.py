"""The muscle's physics: the closed-form theory and the element laws with the right-hand
sides of the AE-PDE-SE model, as pure functions of arrays (no numerics, no I/O).

Modules and their public names:

* theory: Eqs. 7-12, A6-A11: hill_A_N, hill_B_m_s, derive_pde_parameters,
          hyperbola_velocity_m_s, spring_mass_vmax_m_s, G_M_S2, PAPER_MUSCLE; the isometric
          pre-phase's closed form (Eqs. 5, 13, 16): isometric_se_extension_N,
          isometric_slack_time_s
* model: Eqs. 1-6, 13-16: se_force_N, ae_force_N, pde_damping_N_s_m, y1_rate_slope_m_s_N,
         rhs_isometric, rhs_qrf, rhs_qrm, rhs_spring_mass, kappa_v
* timescales: isometric_time_constant_s, qrm_rates_1_s, qrm_time_to_peak_s, decay_time_s (the
              muscle's own time scales, one home each)
"""

# The modules (nothing is imported here, so the package stays light to import).
__all__ = ["theory", "model", "timescales"]
