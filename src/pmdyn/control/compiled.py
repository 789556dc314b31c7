"""Compiled computed-torque and operational-space control: one C step, and the whole sampled loop in C.

:class:`CompiledLaw` runs the control law of a :class:`~pmdyn.control.tracking.ComputedTorque` or
:class:`~pmdyn.control.operational.OperationalSpace` controller as one call of the compiled control library
(:mod:`pmdyn.codegen.control`), which composes the model's generated kernels -- the actuator kinematics
(:class:`~pmdyn.formulations.extended.ActuatorKinematics`) and the ECS->task inverse dynamics
(:func:`~pmdyn.formulations.extended.task_kernel`) -- with the controller's gains; the parameters are the
model's run-time arrays. :func:`run_compiled` runs the whole closed loop of :func:`~pmdyn.control.loop.run_loop`
(ZOH, delay, noise drawn beforehand from the seeded generator, forward kinematics of the measured actuated
coordinates, saturation, RK4 on the plant's compiled right-hand side) in one C call. The Python (numpy) paths
stay the reference: the tests compare the two, and a failure of the compiled code is reported by re-running the
Python path at the failing state, which raises its named error.

Example
-------
>>> from pmdyn.control import ComputedTorque, circle
>>> from pmdyn.control.compiled import compile_law
>>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
>>> ctl = ComputedTorque(ExtendedTask(), circle())
>>> law = compile_law(ctl)
>>> x, xd, _ = ctl.trajectory(0.1)
>>> bool(abs(law.forces_unchecked(0.1, x, xd) - ctl.forces_unchecked(0.1, x, xd)).max() < 1e-6)
True
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..codegen import control as cc
from ..errors import KinematicsError, SimulationError, SingularityError
from ..formulations.extended import TaskSpace
from .operational import OperationalSpace
from .tracking import ComputedTorque

__all__ = ["CompiledLaw", "compile_law", "model_side", "run_compiled", "supported", "InputMap", "compile_input_map"]


class _SideOf:
    """A :class:`~pmdyn.codegen.control.Side` of a TaskSpace with the arrays it points to kept alive."""

    def __init__(self, task: TaskSpace, kernel_rhs, kernel_inv, kernel_kin, p, lim, kidx, n, m, na, ng):
        self.task, self.p, self.lim, self.kidx = task, p, lim, kidx
        self.struct = cc.Side(kernel_rhs, kernel_inv, kernel_kin, p.ctypes.data, lim.ctypes.data,
                              kidx.ctypes.data, len(kidx), n, m, na, ng)


def model_side(task):
    """The compiled control library's view of a model (a TaskSpace with compiled kernels), or None where the
    compiled path does not apply (no C backend, no compiled inverse dynamics, sizes beyond the library's)."""
    if not isinstance(task, TaskSpace) or task.reduced is None or not task.reduced.has_inverse:
        return None
    kin = task.kinematics
    K = kin.kernel
    if K.kind != "c":
        return None
    n, m, na = task.n_indep, task.n_inputs, kin.n_act
    blocks = [K.block(name) for name in ("a", "ad", "add", "J", "guards")]
    ng = blocks[4].shape[0]
    if max(n, m, na) > cc.MAXN or K.n_out > cc.MAXK or m != n:
        return None
    fast = task.reduced
    if not (np.array_equal(kin.p, fast.p) and np.array_equal(kin.lim, fast.lim)):
        return None
    kidx = np.empty(K.n_out, dtype=np.intc)
    base = [0, na, 2 * na, 3 * na, 3 * na + na * n]
    for b, start in zip(blocks, base):
        slots = b.rows if b.name != "J" else b.rows * n + b.cols
        kidx[b.offset:b.offset + b.size] = start + slots
    so, func = fast.entry / "reduced.so", fast.meta["func"]
    return _SideOf(task, cc.address(so, func + "_rhs"), cc.address(fast.inverse_library, func + "_inverse"),
                   cc.address(K.entry / "kernel.so", K.meta["func"]),
                   np.array(fast.p, dtype=float), np.array(fast.lim, dtype=float), kidx, n, m, na, ng)


def supported(controller):
    """Whether ``controller`` runs a law that the compiled library implements (exactly ComputedTorque's or
    OperationalSpace's control law, not a subclass that changes it, e.g. the MPC)."""
    law = type(controller).forces_unchecked
    return law is ComputedTorque.forces_unchecked or law is OperationalSpace.forces_unchecked


class CompiledLaw:
    """The compiled control step of ``controller`` (see :func:`compile_law`).

    ``step(x, xdot, reference)`` returns the inputs for the measured state and the reference
    ``(x_d, xd_d, xdd_d)``; :meth:`forces_unchecked` evaluates the controller's trajectory at t first (the
    controllers' interface). A failing step raises the numpy path's error at the same state.
    """

    def __init__(self, controller, library, side):
        self.controller, self.library, self.side = controller, library, side
        n, m = side.struct.n, side.struct.m
        self.n = n
        law = cc.OSC if type(controller).forces_unchecked is OperationalSpace.forces_unchecked else cc.CTC
        self.law = cc.Law(ctypes.pointer(side.struct), law, controller.kp, controller.kv, controller.cond_limit)
        self.x, self.xd, self.ref = np.zeros(n), np.zeros(n), np.zeros(3 * n)
        self.u, self.info = np.zeros(m), np.zeros(8)
        self._step = cc.Step(ctypes.pointer(self.law), self.x.ctypes.data, self.xd.ctypes.data,
                             self.ref.ctypes.data, self.u.ctypes.data, self.info.ctypes.data)
        self._address = ctypes.addressof(self._step)
        self._call = library.step

    def step(self, x, xdot, reference, t=None):
        """The inputs at the measured state (x, xdot) for the reference (x_d, xd_d, xdd_d)."""
        n = self.n
        self.x[:], self.xd[:] = x, xdot
        self.ref[:n], self.ref[n:2 * n], self.ref[2 * n:] = reference
        code = self._call(self._address)
        if code:
            self.fail(code, t, self.x.copy(), self.xd.copy())
        return self.u.copy()

    def forces_unchecked(self, t, x, xdot):
        """The controller's :meth:`~pmdyn.control.tracking.ComputedTorque.forces_unchecked`, compiled."""
        return self.step(x, xdot, self.controller.trajectory(t), t)

    def fail(self, code, t, x, xdot):
        """Raise the error of a failed compiled step: the numpy path's, re-run at the same state."""
        t = 0.0 if t is None else float(t)
        self.controller.forces_unchecked(t, x, xdot)
        what = cc.CODES.get(code, cc.CODES.get(10 * (code // 10), f"code {code}"))
        raise SingularityError(f"the compiled control step failed at t = {t:.6g} s ({what}, code {code}) but the "
                               f"numpy path did not: info = {self.info[:4].tolist()}")


def compile_law(controller):
    """The compiled control law of a ComputedTorque or OperationalSpace controller, or None where it does not
    apply (the MPC, no C compiler, a model without compiled kernels)."""
    if not supported(controller):
        return None
    library = cc.library()
    if library is None:
        return None
    side = model_side(controller.task)
    if side is None or (type(controller).forces_unchecked is ComputedTorque.forces_unchecked
                        and side.struct.na != side.struct.n):
        return None
    return CompiledLaw(controller, library, side)


def run_compiled(law, plant_side, reference, y0, steps, dt, delay, noise, force_limit, substeps):
    """The closed loop of :func:`~pmdyn.control.loop.run_loop` in one C call.

    Parameters
    ----------
    law : CompiledLaw
    plant_side : the plant's :func:`model_side`
    reference : (steps, 3 n) array, the reference (x_d, xd_d, xdd_d) at each sample
    y0 : (2 n,) initial state
    noise : (steps, n_actuated) array of the measurement noise, or None
    force_limit : float or None

    Returns
    -------
    (Y, D, U, S, C): states, demanded and applied inputs, wall and CPU time of each control step.
    """
    P = plant_side.struct
    n, m = P.n, P.m
    arrays = dict(ref=np.ascontiguousarray(reference, dtype=float),
                  noise=np.zeros((steps, P.na)) if noise is None else np.ascontiguousarray(noise, dtype=float),
                  y0=np.array(y0, dtype=float), Y=np.empty((steps, 2 * n)), D=np.empty((steps, m)),
                  U=np.empty((steps, m)), S=np.empty(steps), C=np.empty(steps), meas=np.empty((steps, 2 * n)),
                  fail=np.zeros(2 + 2 * cc.MAXN + 4))
    loop = cc.Loop(ctypes.pointer(law.law), ctypes.pointer(P), steps, substeps, delay, int(noise is not None),
                   int(force_limit is not None), dt, 0.0 if force_limit is None else force_limit,
                   *[arrays[k].ctypes.data for k in ("ref", "noise", "y0", "Y", "D", "U", "S", "C", "meas", "fail")])
    code = law.library.loop(ctypes.byref(loop))
    if code:
        _loop_failed(code, law, plant_side, arrays["fail"], dt, n)
    return arrays["Y"], arrays["D"], arrays["U"], arrays["S"], arrays["C"]


def _loop_failed(code, law, plant_side, fail, dt, n):
    k, stage = int(fail[0]), int(fail[1])
    t = k * dt
    state = fail[2:2 + 2 * n].copy()
    info = fail[2 + 2 * cc.MAXN:].tolist()
    if stage == 0:
        law.fail(code, t, state[:n], state[n:])
    if stage == 1:
        plant_side.task.rhs_unchecked(t, state)          # raises the plant's named error
    if stage in (2, 4):
        task = law.controller.task if stage == 2 else plant_side.task
        task.kinematics(state[:n], np.zeros(n))            # raises the IK's KinematicsError
    if stage == 5:
        raise SingularityError(f"closed loop at t = {t:.6g} s: forward kinematics of the measured actuated "
                               f"coordinates met a singular Jacobian at the estimate "
                               f"{np.array2string(state[:n], precision=5)}", matrix="dtheta/dx", time=t)
    err = KinematicsError if code in (2, 4) else SimulationError
    raise err(f"the compiled closed loop failed at t = {t:.6g} s (stage {stage}, code {code}: "
              f"{cc.CODES.get(code, cc.CODES.get(10 * (code // 10), '?'))}) but the Python path did not: info = {info}")


class InputMap:
    """:func:`~pmdyn.control.operational.input_map` of a model in one compiled call: ``(G, g) = imap(x, xdot, t)``
    with ``u = G xdd + g`` (the same generated inverse dynamics, n + 1 evaluations in C)."""

    def __init__(self, task, library, side):
        self.task, self.library, self.side = task, library, side
        n, m = side.struct.n, side.struct.m
        self.n = n
        self.y, self.G, self.g, self.info = np.zeros(2 * n), np.zeros((m, n)), np.zeros(m), np.zeros(8)
        self._args = [ctypes.addressof(side.struct)] + [b.ctypes.data for b in (self.y, self.G, self.g, self.info)]
        self._call = library.input_map

    def __call__(self, x, xdot, t=None):
        n = self.n
        self.y[:n], self.y[n:] = x, xdot
        code = self._call(*self._args)
        if code:
            self.task.inverse_unchecked(t, self.y.copy(), np.zeros(n))      # raises the model's named error
            raise SingularityError(f"the compiled input map failed (code {code}) but the model's inverse dynamics "
                                   f"did not: info = {self.info[:4].tolist()}")
        return self.G.copy(), self.g.copy()


def compile_input_map(task):
    """The compiled :class:`InputMap` of a model, or None where it does not apply (no C compiler, no compiled
    kernels)."""
    library = cc.library()
    side = None if library is None else model_side(task)
    return None if side is None else InputMap(task, library, side)
