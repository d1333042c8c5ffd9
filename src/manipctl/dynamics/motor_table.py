"""The flat motor table of the compiled kernels: one row per joint-side motor quantity (methods §2.1).

Every compiled kernel that needs the drives (model A and model B in the simulator, the generated dynamics
callbacks of :mod:`manipctl.dynamics.codegen`, model B's coefficient kernel of
:mod:`manipctl.dynamics.modelb`) reads an (8, N) float64 array with the rows::

    0 J_r = J_m n^2   1 B_r = B_m n^2   2 K_r = K_a n   3 R_a   4 L_a   5 K_b n   6 K_E   7 K_u

The simulator appends its drive rows (current limit, reference current, K_a) after these
(:func:`manipctl.simulation.plant.drive_table`); kernels that read rows 0-7 only take either.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MOT_JR", "MOT_BR", "MOT_KR", "MOT_RA", "MOT_LA", "MOT_KB", "MOT_KE", "MOT_KU", "N_MOT_DYNAMICS",
           "motor_table"]

MOT_JR, MOT_BR, MOT_KR, MOT_RA, MOT_LA, MOT_KB, MOT_KE, MOT_KU = range(8)
#: Rows of the motor table that the dynamics read.
N_MOT_DYNAMICS = 8


def motor_table(motors) -> np.ndarray:
    """The (8, N) motor array of :class:`~manipctl.dynamics.integrated.MotorArrays` (rows above)."""
    return np.ascontiguousarray(np.stack([
        motors.J_r, motors.B_r, motors.K_r, motors.resistance, motors.inductance,
        motors.back_emf_joint, motors.K_E, motors.K_u]), dtype=np.float64)
