# Overrides of config/config.yaml for the pipeline smoke tests: one muscle, few conditions.
# (tests/pipeline_helpers.py merges these into the default config; `muscles` is replaced.)
muscles:
  tiny_muscle:
    F_max_N: 10.0
    hill_A_N: 2.0
    hill_B_m_s: 0.05
    kappa_v: 0.0
    k_SE_N_m: 2000.0
t_release_s: 2.0
qrf:
  force_min_N: 0.5
  force_min_fraction: null  # the tests use the absolute force_min_N
  steps: 4
  repeats: 2
qrm:
  weight_fractions: [0.0981, 0.3924, 0.7848]  # 0.1, 0.4, 0.8 kg of the 10 N muscle
  t_max_s: 60.0
output:
  dt_s: 0.001
  prephase_dt_s: 0.05
hw:
  seeds: [7, 8, 9, 10, 11]
  qrm_repeats: 2
  qrm_weight_fractions: [0.0981, 0.3924]  # 0.1, 0.4 kg
  qrm_record_after_s: 1.5
beyond:
  manifold:
    inertia_numbers: [0.00069444444, 0.034722222, 0.69444444]  # 0.02, 1, 20 kg (D^2/k = 28.8 kg)
    load_fractions: [0.1, 0.5]
  identifiability:
    qrf_steps: 3
    qrf_repeats: 1
    qrm_weight_fractions: [0.0981, 0.3924]
    qrm_repeats: 1
    max_iterations: 30
  design:
    qrf_steps: 3
    qrm_weight_fractions: [0.0981, 0.3924, 0.6867]
    factors:
      control_rate_Hz: [500, 1000]
      motor_coulomb_scale: [0.0, 1.0]
      encoder_counts_per_rev: [20000]
      k_SE_scale: [1.0]
      frictionless_control_rate_Hz: [1000]
