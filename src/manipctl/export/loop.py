"""An exported C law in the loop: the simulator's plant driven by the compiled drive code.

:class:`CLaw` wraps an export opened with :func:`manipctl.export.build.load_export` so that
:func:`manipctl.simulation.simulate_reference` (``law=``) calls the C ``step`` of every joint (and the
C coordinator) instead of the design's own law: the C code sees only what a drive would (its
measurements, the coordinator's message, the joints' applied voltages) and keeps its own state
(sample counter, held values).
"""

from __future__ import annotations

import numpy as np

from manipctl.export.laws import ExportedLaws

__all__ = ["CLaw"]


class CLaw:
    """The law of a loaded export, with the call signature of the simulator's reference kernels.

    Parameters
    ----------
    laws : ExportedLaws
        What was exported (joint names, the law's measurement pattern).
    loaded : LoadedExport
        The compiled export (``ffi``, ``lib``).
    """

    def __init__(self, laws: ExportedLaws, loaded):
        self.laws, self.ffi, self.lib = laws, loaded.ffi, loaded.lib
        n = laws.n
        self.states = [self.ffi.new(f"mc_{c}_state *") for c in laws.c_names]
        self.inputs = [self.ffi.new(f"mc_{c}_input *") for c in laws.c_names]
        self.steps = [getattr(self.lib, f"mc_{c}_step") for c in laws.c_names]
        self.inits = [getattr(self.lib, f"mc_{c}_init") for c in laws.c_names]
        self.msg = self.ffi.new("mc_message *") if laws.hierarchical else None
        self.cstate = self.ffi.new("mc_coordinator_state *") if laws.hierarchical else None
        self._x = self.ffi.new(f"mc_real[{3 * n}]")
        self._u = self.ffi.new(f"mc_real[{n}]")
        self.applied: list[np.ndarray] = []  # the voltage each step returned, per sample
        self._started = False

    def init(self, qd: np.ndarray, i_a: np.ndarray) -> None:
        """Start every joint (and the coordinator) from the measured velocity and current."""
        for j, f in enumerate(self.inits):
            f(self.states[j], float(qd[j]), float(i_a[j]))
        if self.cstate is not None:
            self.lib.mc_coordinator_init(self.cstate)
        self.applied = []
        self._started = True

    def coordinator(self, kc: int, xt, x, u_prev) -> np.ndarray:
        if self.cstate.kc != min(kc, self.laws.n_coord):
            raise RuntimeError(f"coordinator sample {kc} called out of order (C state at {self.cstate.kc})")
        for m, v in enumerate(x):
            self._x[m] = float(v)
        for j, v in enumerate(u_prev):
            self._u[j] = float(v)
        self.lib.mc_coordinator_update(self.cstate, self._x, self._u, self.msg)
        return np.array([self.msg.value[j] for j in range(self.laws.n)], dtype=float)

    def control(self, k: int, xt, x, coord) -> tuple[np.ndarray, np.ndarray]:
        if not self._started:
            raise RuntimeError("CLaw.init was not called")
        n = self.laws.n
        ucmd, flags, applied = np.empty(n), np.empty(n), np.empty(n)
        for j in range(n):
            st = self.states[j]
            if st.k != min(k, self.laws.n_samples):
                raise RuntimeError(f"joint {j}: control sample {k} called out of order (C state at {st.k})")
            inp = self.inputs[j]
            if self.laws.needs_all:
                for m in range(3 * n):
                    inp.x[m] = float(x[m])
            else:
                inp.q, inp.qd, inp.qdd = float(x[3 * j]), float(x[3 * j + 1]), float(x[3 * j + 2])
            if self.msg is not None:
                applied[j] = self.steps[j](st, inp, self.msg)
            else:
                applied[j] = self.steps[j](st, inp)
            ucmd[j] = st.u_cmd
            flags[j] = float(st.outside_layer)
        self.applied.append(applied)
        return ucmd, flags
