"""The emulated hardware-in-the-loop rig (paper Sect. 2.4: controller, actuator, plant,
sensors) and the calibration of its unknown values against the paper's hardware results.

Modules and their public names:

* emulator: Rig, emulate, qrf_sweep, qrm_sweep, recording_table, scale_to_muscle,
            stability_problems, seeded_rng
* kernel: the emulator's 1 kHz time loop compiled (numba, cached, compiled on first use)
* calibrate: search, sensitivity, ablation, evaluate, TARGETS, rank
"""

# The modules (nothing is imported here, so the package stays light to import).
__all__ = ["emulator", "kernel", "calibrate"]
