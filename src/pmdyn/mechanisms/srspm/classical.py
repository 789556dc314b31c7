"""The classical formulations of the SRSPM: configuration, actuator and task space (thesis Sec. 2.3-2.5, 4.2-4.4).

All three use one model, the 18-coordinate configuration-space description
(:func:`pmdyn.mechanisms.srspm.configuration.configuration_mechanism`: q = (phi_1..6, psi_1..6, l_1..6), 12
rigid-body constraints on the leg tips), derived once and generated as one jointly CSE'd kernel
(:class:`ConfigurationModel`):

* :class:`Configuration` (Sec. 2.3/4.2): state (q, qdot) in R^36; forward dynamics with Lagrange multipliers
  (thesis Eqs. 2.4-2.9, :func:`pmdyn.formulations.constrained.multipliers`) and, as in the thesis, **no
  constraint stabilisation**, so eta drifts with the integration error (the checks e1..e3 measure it).
* :class:`Actuator` (Sec. 2.4/4.3): state (l, ldot); the passive angles phi = (phi_i, psi_i) come from
  Newton-Raphson root tracking on the 12 constraints (warm-started from the last solution, tolerance 1e-13,
  at most 25 iterations), qdot = J_q,theta ldot with J_q,theta = [-J_eta,phi^-1 J_eta,theta; I]. It stops at
  the gain-type singularity, where J_eta,phi loses rank, with a
  :class:`~pmdyn.errors.SingularityError` that gives the time, the condition number and det(J_eta,phi).
* :class:`Task` (Sec. 2.5/4.4, conventions §4.4): state (x, xdot), x = (p, c); the closed-form IK gives q at
  every call and qdot = J_q,theta J_theta,x xdot, with J_theta,x = dl/dx the analytic leg Jacobian
  (:func:`pmdyn.mechanisms.srspm.kinematics.leg_jacobian`), so that the 18-dimensional M, h, G are mapped to the pose.

The derivative terms never differentiate a mapping matrix numerically: with S the velocity map,
qdd = S (independent accelerations) + c, where c comes from the constraint bias gamma = (dJ_eta/dt) qdot
(as in :class:`~pmdyn.formulations.constrained.Projection`) and, for the task space, from the leg-length bias
(dJ_theta,x/dt) xdot, i.e. the closed-form leg accelerations at xddot = 0
(:func:`~pmdyn.mechanisms.srspm.kinematics.ik_acceleration`).

How the model is derived (:func:`derive_configuration`)
--------------------------------------------------------
Applied to this mechanism as it stands, the engine (:func:`pmdyn.symbolic.derive`) is correct but does not
finish in reasonable time: the platform rotation is a cubic polynomial in the leg tips, and the engine
simplifies each column of its angular-velocity Jacobian (R^T dR/dq_k)^vee by expanding it in sines and
cosines (on a loaded 2-core machine the first of the nine columns was still unfinished after 25 minutes;
``simplify_mass=False`` does not help, the Jacobian columns are simplified regardless). The thesis's Table 4.1
(13 MB for M, 748 MB for C in Mathematica) records the same blow-up. The composed route used here gets the
same (algebraically equal) M, h, G, J, gamma out of the engine in about 15 s:

1. the legs and the 12 constraints are derived by the engine directly (as in the ECS model);
2. the engine derives the platform as a *free* body whose coordinates are its pose entries z = (p, the nine
   entries of R) -- a tiny derivation, because then R^T dR/dz_k is linear in z;
3. the pose entries are polynomials z(a) of the leg tips a (18 tip coordinates,
   :func:`~pmdyn.mechanisms.srspm.configuration.platform_in_tips`) and the tips are a(q); the Jacobian
   B = dz/dq = (dz/da)(da/dq) and the bias (dB/dt) qdot = (dz/da)((dA/dt) qdot) + (d(dz/da adot)/da) adot are
   formed by sympy differentiation at each level;
4. the free body's Jacobians are carried over by the chain rule, Jv = Jv_z B and Jw = Jw_z B (exactly the
   engine's (R^T dR/dq)^vee, which is linear in dR), the velocity biases likewise, and the engine's body
   formulas M += m Jv^T Jv + Jw^T I Jw, h += m Jv^T (dJv/dt qdot) + Jw^T (I (dJw/dt qdot) + w x I w),
   G += B^T G_z are applied to them.

The tests check the result against those body formulas evaluated numerically from the description itself
(exact derivatives of every body's pose, no composition).

Nothing is simplified after the composition: the expressions stay products of shared sub-trees, large when
counted as trees (the "raw" operation count, the analogue of Mathematica's ByteCount), small after the
kernel's joint CSE. The reference path (:meth:`ConfigurationModel.reference`) therefore evaluates the
expression graph directly, each distinct node once, instead of printing the trees as Python source.
"""

from __future__ import annotations

import functools
import math
import os
import time
from functools import cached_property

import numpy as np
from ...lazy import sympy as sp

from ...codegen import cache, keys
from ...codegen.driver import mapped, tracked
from ...codegen.kernel import Kernel, generate
from ...codegen.model import Model, Terms
from ...description import Body, Mechanism
from ...errors import SingularityError
from ...kinematics.rotations import cayley_inverse
from .kinematics import ik, ik_acceleration, ik_velocity, leg_jacobian
from ...kinematics.tracking import newton
from .configuration import (LENGTHS, check_platform_frame, configuration_mechanism,
                                              platform_in_tips, platform_pose_numeric)
from .description import inverse_kinematics, parameter_values, stroke_symbols
from .parameters import SRSPMParameters
from ... import validation as check
from ...symbolic.graph import fold, free_symbols_all
from ...symbolic.inverse import jets
from ...symbolic.lagrange import Dynamics, derive, time_derivative_times
from ...numerics import condition_number
from ...formulations import manifest
from ...formulations.constrained import COND_LIMIT, Formulation, Projection, consistency, multipliers, solve_spd

__all__ = ["CLASSICAL", "Actuator", "Configuration", "ConfigurationModel", "Task", "configuration_model",
           "derive_composed", "derive_configuration"]

PASSIVE = slice(0, 12)


# ---------------------------------------------------------------------------------------------------
# derivation
def derive_composed(mech: Mechanism, poses, intermediates, simplify=True, timings=None) -> Dynamics:
    """Derive a mechanism's dynamics, taking the bodies named in ``poses`` through their pose entries.

    Parameters
    ----------
    mech : the mechanism (coordinates q)
    poses : {body name: (position(a), rotation(a))}, the body's pose written in intermediate symbols a;
        ``mech``'s body must be exactly these expressions with a replaced by a(q) (checked)
    intermediates : (a, a(q)), the intermediate symbols and their expressions in q
    simplify : passed to the engine as ``simplify_mass`` for the direct part and the free bodies
    timings : optional dict, filled with the seconds of each step

    Returns the :class:`~pmdyn.symbolic.lagrange.Dynamics` of ``mech`` (``Jv``/``Jw`` of every body included).
    See the module docstring for the steps; the result equals the engine's direct derivation algebraically
    (the tests check it numerically).
    """
    q, qd = mech.coordinates, mech.speeds()
    qdv = sp.Matrix(qd)
    tim = timings if timings is not None else {}
    t0 = time.perf_counter()
    a, a_q = tuple(intermediates[0]), sp.Matrix(list(intermediates[1]))
    ad = tuple(sp.Symbol(f"{s.name}_d", real=True) for s in a)
    A = a_q.jacobian(list(q))                          # da/dq
    ad_q = A * qdv                                     # adot
    abias_q = time_derivative_times(ad_q, q, qd)      # (dA/dt) qdot
    rep_a = dict(zip(a, a_q))
    rep_a.update(zip(ad, ad_q))
    tim["intermediates"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    direct = [b for b in mech.bodies if b.name not in poses]
    rest = Mechanism(f"{mech.name}-direct", q, direct, mech.gravity, mech.constraints, mech.inputs, mech.forces)
    d = derive(rest, simplify_mass=simplify)
    tim["direct"] = time.perf_counter() - t0
    M, h, G, T, V = d.M, d.h, d.G, d.T, d.V
    Jv, Jw = dict(d.Jv), dict(d.Jw)
    for body in mech.bodies:
        if body.name not in poses:
            continue
        t1 = time.perf_counter()
        pos_a, rot_a = (sp.Matrix(x) for x in poses[body.name])
        if pos_a.xreplace(rep_a) != body.position or rot_a.xreplace(rep_a) != body.rotation:
            raise ValueError(f"body {body.name!r}: the pose given in the intermediate symbols is not the "
                             "mechanism's body pose")
        zp = sp.symbols(f"{body.name}__p0:3", real=True)
        zr = sp.symbols(f"{body.name}__r0:9", real=True)
        free = Body(body.name, body.mass, body.inertia, sp.Matrix(zp), sp.Matrix(3, 3, zr))
        sub = Mechanism(f"{mech.name}-{body.name}-free", zp + zr, [free], mech.gravity)
        ds = derive(sub, simplify_mass=simplify)       # the engine on the free body (M_z, Jv_z, Jw_z, ...)
        t2 = time.perf_counter()
        z, zd_sym = sub.coordinates, sub.speeds()
        z_a = sp.Matrix(list(pos_a) + list(rot_a))     # the pose entries as polynomials of the tips
        Ba = z_a.jacobian(list(a))
        zbias_a = time_derivative_times(Ba * sp.Matrix(ad), a, ad)
        Ba_q = Ba.xreplace(rep_a)
        B = Ba_q * A                                   # dz/dq
        zd = Ba_q * ad_q                               # zdot = B qdot
        zbias = Ba_q * abias_q + zbias_a.xreplace(rep_a)   # (dB/dt) qdot
        rep = dict(zip(z, z_a.xreplace(rep_a)))
        rep.update(zip(zd_sym, zd))
        zdv = sp.Matrix(zd_sym)
        Jv_z, Jw_z = ds.Jv[body.name], ds.Jw[body.name]
        # the chain rule: Jacobians and velocity biases of the body in q
        Jv_b, Jw_b = Jv_z.xreplace(rep) * B, Jw_z.xreplace(rep) * B
        a_bias = Jv_z.xreplace(rep) * zbias + time_derivative_times(Jv_z * zdv, z, zd_sym).xreplace(rep)
        al_bias = Jw_z.xreplace(rep) * zbias + time_derivative_times(Jw_z * zdv, z, zd_sym).xreplace(rep)
        w = Jw_z.xreplace(rep) * zd
        m, I = body.mass, sp.Matrix(body.inertia)
        # the engine's body formulas (pmdyn.symbolic.lagrange.derive) with these Jacobians
        M = M + m * Jv_b.T * Jv_b + Jw_b.T * I * Jw_b
        h = h + m * Jv_b.T * a_bias + Jw_b.T * (I * al_bias + w.cross(I * w))
        G = G + B.T * ds.G.xreplace(rep)
        T = T + ds.T.xreplace(rep)
        V = V + ds.V.xreplace(rep)
        Jv[body.name], Jw[body.name] = Jv_b, Jw_b
        tim[f"{body.name}-free"] = t2 - t1
        tim[f"{body.name}-compose"] = time.perf_counter() - t2
    allowed = set(q) | set(qd) | set(mech.parameters) | set(mech.inputs)
    for name, mat in (("M", M), ("h", h), ("G", G)):
        stray = free_symbols_all(mat) - allowed          # on the graph: the trees share sub-trees many times
        if stray:                                      # pragma: no cover - a bug in the composition
            raise AssertionError(f"{name} still contains intermediate symbols {sorted(map(str, stray))}")
    return Dynamics(mech, q, qd, M, h, G, d.Q, d.J, d.gamma, d.eta, T, V, Jv, Jw)


def derive_configuration(mech: Mechanism | None = None, timings=None) -> Dynamics:
    """The dynamics of the configuration-space SRSPM by the composed route (module docstring)."""
    mech = configuration_mechanism() if mech is None else mech
    tips, tips_q, p_a, R_a = platform_in_tips()
    return derive_composed(mech, {"platform": (p_a, R_a)}, (tips, tips_q), timings=timings)


# ---------------------------------------------------------------------------------------------------
# reference evaluation of large expression graphs
@functools.lru_cache(maxsize=None)
def _functions():
    """{sympy function: its math counterpart} (built on first use: sympy is imported only when needed)."""
    return {sp.sin: math.sin, sp.cos: math.cos, sp.tan: math.tan, sp.exp: math.exp, sp.log: math.log,
            sp.Abs: abs, sp.atan2: math.atan2}


def evaluate_graph(exprs, values):
    """Evaluate sympy expressions in double precision by walking their graph, each distinct node once.

    ``values`` maps every free symbol to a float. This is the plain-sympy reference for expressions too
    large to print as source (no CSE, no generated code: each node is computed from its own arguments).
    """
    def leaf(node):
        if node.is_Number:
            return float(node)
        if node.is_Symbol:
            raise KeyError(f"no value for symbol {node}")
        return None

    def combine(node, args):
        if node.is_Add:
            return math.fsum(args)
        if node.is_Mul:
            return float(math.prod(args))
        if node.is_Pow:
            return float(args[0] ** args[1])
        if node.func in _functions():
            return float(_functions()[node.func](*args))
        raise TypeError(f"evaluate_graph: unsupported node {node.func}")

    return fold(exprs, leaf, combine, memo=dict(values))


def route_tag():
    """Cache-key tag of the derivation route: its name plus a hash of the code of the composed derivation,
    so that editing that code regenerates the kernels (the description's own hash covers the mechanism)."""
    return "rotation|composed:platform-via-pose-entries-and-tips|" + keys.sources(__name__)[:16]


class ConfigurationModel(Model):
    """The generated configuration-space model (fast path: one jointly CSE'd kernel, cached on disk).

    ``dynamics`` is derived by :func:`derive_configuration` on first use and kept in the cache (a later process
    loads it); ``derivation_seconds`` records its steps when it is derived in this process. :meth:`reference` evaluates the plain symbolic expressions.
    """

    def __init__(self, backend=None):
        self.derivation_seconds = {}
        super().__init__(configuration_mechanism(), angular=route_tag(), backend=backend)

    @cached_property
    def dynamics(self) -> Dynamics:
        def derivation():
            t0 = time.perf_counter()
            d = derive_configuration(self.mechanism, timings=self.derivation_seconds)
            self.derivation_seconds["total"] = time.perf_counter() - t0
            return d

        return self._remembered(derivation)

    def _values(self, q, qd, u, p):
        m = self.mechanism
        vals = dict(zip(m.coordinates, map(float, q)))
        vals.update(zip(m.speeds(), map(float, qd)))
        vals.update(zip(m.inputs, map(float, u) if u is not None and len(u) else [0.0] * len(m.inputs)))
        vals.update(zip(m.parameters, map(float, p)))
        return vals

    def reference(self, q, qd, u, p):
        """M, h, G, Q, J, gamma from the plain symbolic expressions (graph evaluation, no CSE, no codegen);
        the arguments in the order of :meth:`~pmdyn.codegen.model.Model.evaluate` (u None: zero)."""
        d = self.dynamics
        mats = [d.M, d.h, d.G, d.Q, d.J, d.gamma]
        flat = evaluate_graph([e for mat in mats for e in mat], self._values(q, qd, u, p))
        out, k = [], 0
        for mat in mats:
            size = mat.rows * mat.cols
            out.append(np.array(flat[k:k + size]).reshape(mat.shape))
            k += size
        M, h, G, Q, J, gamma = out
        return Terms(M, h[:, 0], G[:, 0], Q[:, 0], J, gamma[:, 0])

    def reference_energy(self, q, qd, p):
        d = self.dynamics
        T, V = evaluate_graph([d.T, d.V], self._values(q, qd, None, p))
        return T, V


_MODELS = {}


def configuration_model(backend=None) -> ConfigurationModel:
    """The generated configuration-space model (kernels loaded once per process and backend): from the SRSPM's
    manifest record when its kernels are cached (no description built, no sympy imported,
    :mod:`pmdyn.formulations.manifest`), else by the full path (which writes the record)."""
    from .specification import SPEC

    slot = ["classical-configuration-model", backend or os.environ.get("PMDYN_BACKEND") or "auto"]
    memo = tuple(slot)
    if memo not in _MODELS:
        rec = manifest.lookup(SPEC, slot)
        model = None if rec is None else ConfigurationModel.load(rec, configuration_mechanism)
        if model is None:
            model = ConfigurationModel(backend=backend)
            manifest.record(SPEC, slot, model.record())
        else:
            model.derivation_seconds = {}
        _MODELS[memo] = model
    return _MODELS[memo]


# ---------------------------------------------------------------------------------------------------
# formulations
def _where(t):
    return f" at t = {t:.6g} s" if t is not None else ""


def _with_time(exc: SingularityError, t, y, matrix=None, prefix=""):
    """The same singularity with the time in its message and attributes (and optionally renamed)."""
    if exc.time is not None and matrix is None and not prefix:
        return exc                          # already complete
    msg = str(exc) if (t is None or "t = " in str(exc)) else f"{exc}{_where(t)}"
    return SingularityError(prefix + msg, matrix=matrix or exc.matrix, cond=exc.cond, det=exc.det,
                            time=t if exc.time is None else exc.time,
                            state=None if y is None else np.array(y, dtype=float))


class _Classical(Formulation):
    """What the three formulations share: the model, the parameters, the constraint split, the outputs."""

    n_indep = 6
    n_inputs = 6
    n_task = 6          # the platform pose
    n_actuated = 6      # the leg lengths

    @staticmethod
    def _initial_arguments(x0, xdot0):
        return check.pose(x0, "x0"), None if xdot0 is None else check.pose(xdot0, "xdot0", 1)

    def __init__(self, params: SRSPMParameters | None = None, backend=None, cond_limit=COND_LIMIT):
        self.params = params if params is not None else SRSPMParameters.thesis()
        check_platform_frame(self.params)
        self.model = configuration_model(backend)
        self.p = self.model.parameters(parameter_values(self.params))
        self.cond_limit = cond_limit
        self.forces = np.zeros(6)
        bJ = self.model.constraint_kernel.block("J")
        # independent = the actuated leg lengths; J_eta,phi (12 x 12) is one dense block
        self.projection = Projection(18, list(range(12, 18)), bJ.rows, bJ.cols, 12)

    # the actuator-space velocity map ---------------------------------------------------------------
    def actuator_basis(self, J, t=None):
        """(J_q,theta, solve) at the constraint Jacobian J: qdot = J_q,theta ldot with
        J_q,theta = [-J_eta,phi^-1 J_eta,theta; I_6], and solve(b) = J_eta,phi^-1 b.

        Raises SingularityError (matrix "J_eta,phi", with the time, condition number and determinant) when
        J_eta,phi is singular: the gain-type singularity of thesis Sec. 2.4."""
        solve = self.projection.solver.inverse(J[:, PASSIVE], _where(t), self.cond_limit, name="J_eta,phi")
        S = np.zeros((18, 6))
        S[LENGTHS] = np.eye(6)
        S[PASSIVE] = -solve(J[:, LENGTHS])
        return S, solve

    def passive_jacobian(self, q):
        """(det, condition number) of J_eta,phi = d eta / d(phi, psi) at q (1-norm condition number)."""
        _, J = self.model.constraints(q, self.p)
        Jp = J[:, PASSIVE]
        try:
            cond = condition_number(Jp)
        except np.linalg.LinAlgError:
            cond = math.inf
        return float(np.linalg.det(Jp)), cond

    # outputs ---------------------------------------------------------------------------------------
    def checks(self, t, y):
        """Thesis Sec. 4.2 checks at one state: (e1, e2, e3, E) = (max|eta|, max|J qd|, max|J qdd + gamma|, T + V)
        on the 12 constraints of the configuration space."""
        _, q, qd, qdd, T = self.accelerations(t, y)
        e1, e2, e3, energy = consistency(self.model, self.p, q, qd, qdd, T)
        return float(e1), float(e2), float(e3), energy

    def energy(self, q, qd):
        """Total mechanical energy T + V (J)."""
        kin, pot = self.model.energy(q, qd, self.p)
        return kin + pot

    def pose(self, q):
        """The platform pose (p, c) recovered from the leg tips of q (conventions §4.1 frame, Cayley
        parameters by :func:`~pmdyn.kinematics.rotations.cayley_inverse`)."""
        p, R = platform_pose_numeric(self.params, q)
        return np.concatenate([p, cayley_inverse(R)])

    def legs(self, q):
        return np.asarray(q)[LENGTHS]

    def _accelerations_at(self, t, y, forces=None):
        """(independent accelerations, q, qd, qdd, terms) at the state y; singularities carry the time."""
        try:
            return self._accelerations(t, y, forces)
        except SingularityError as exc:
            raise _with_time(exc, t, y) from None


class _Driven:
    """The C path of a classical formulation for GSL's driver (:mod:`pmdyn.simulation.compiled`): the right-hand
    side in C around the configuration model's compiled kernels (:func:`pmdyn.codegen.driver.tracked`), the
    outputs q, legs and energy sampled in C; the pose comes from q by :meth:`_Classical.pose` (numeric FK of
    the leg tips) in :meth:`driver_outputs`."""

    _c = None
    _multipliers = False

    def _tracked(self):
        if self._c is None and self.model.kernel.kind == "c":
            indep = list(range(18)) if self._multipliers else list(range(18))[LENGTHS]
            dep = [] if self._multipliers else list(range(18))[PASSIVE]
            self._c = tracked(self.model, indep, dep, self.p, getattr(self, "tol", 1e-13),
                              getattr(self, "max_iter", 25), self.cond_limit, multipliers=self._multipliers)
        return self._c

    def driver_rhs(self):
        """(address, context) of the right-hand side in C, or None (call after :meth:`initial_state`)."""
        tr = self._tracked()
        if tr is None:
            return None
        tr.u[:6] = self.forces
        if getattr(self, "_guess", None) is not None:
            tr.guess[:] = self._guess
        return tr.rhs_address, tr.ctx

    def driver_sampler(self):
        """(sampler, p, lim) of the outputs in C: q (18), the leg lengths and the energy of each row."""
        tr = self._tracked()
        if tr is None:
            return None
        return tr.sampler(self.model.energy_kernel, list(range(18)), list(range(18))[LENGTHS]), self.p, np.zeros(1)

    def driver_sync(self):
        """Take the C tracker's warm start back after a run in C."""
        if self._c is not None and not self._multipliers and hasattr(self._c, "guess"):
            self._guess = self._c.guess.copy()

    def driver_outputs(self, out):
        """The driver's rows (q, legs, energy) as (pose, legs, energy) rows."""
        pose = np.array([self.pose(row[:18]) for row in out])
        return np.column_stack([pose, out[:, 18:24], out[:, 24]])


class Configuration(_Driven, _Classical):
    """Configuration space (thesis Sec. 2.3/4.2): state (q, qdot), q = (phi, psi, l), with multipliers.

    The 12 constraints are enforced only at the acceleration level (no stabilisation, as in the thesis), so
    max|eta| grows with the integration error. Nothing here inverts J_eta,phi, so the run continues through
    the actuator-space singular pose (thesis Fig. 6.2); in the free fall from x0 = (0, 0, 1.1, 0, 0, 0) it
    keeps falling through the base plane, as the ECS run does.
    """

    name = "configuration"
    n_indep = 18
    _multipliers = True

    def initial_state(self, x0, xdot0=None):
        """q0 from the closed-form IK of the pose x0, qdot0 from its rates (so J qdot0 = 0)."""
        x0, xdot0 = self._initial_arguments(x0, xdot0)
        theta, phi, psi = ik(self.params, x0)
        qd0 = np.zeros(18)
        if xdot0 is not None:
            ld, phid, psid = ik_velocity(self.params, x0, xdot0)
            qd0 = np.concatenate([phid, psid, ld])
        return np.concatenate([phi, psi, theta, qd0])

    def configuration(self, y, t=None):
        return np.asarray(y[:18], dtype=float)

    def expand(self, y, t=None):
        """(q, qdot, None) at the state y = (q, qdot)."""
        y = np.asarray(y, dtype=float)
        return y[:18], y[18:], None

    def _accelerations(self, t, y, forces=None):
        q, qd, _ = self.expand(y, t)
        u = self.forces if forces is None else forces
        T = self.model.evaluate(q, qd, u, self.p)
        qdd, _ = multipliers(T.M, T.h, T.G, T.J, T.gamma, T.Q, self.cond_limit)
        return qdd, q, qd, qdd, T

    def multipliers(self, t, y, forces=None):
        """The Lagrange multipliers lambda (12) at the state y (thesis Eq. 2.6)."""
        q, qd, _ = self.expand(y, t)
        T = self.model.evaluate(q, qd, self.forces if forces is None else forces, self.p)
        return multipliers(T.M, T.h, T.G, T.J, T.gamma, T.Q, self.cond_limit)[1]


class Actuator(_Driven, _Classical):
    """Actuator space (thesis Sec. 2.4/4.3): state (l, ldot). The passive angles are tracked by
    Newton-Raphson on the 12 constraints from the last solution (thesis Method 3)."""

    name = "actuator"
    indep = list(range(12, 18))

    def __init__(self, params=None, backend=None, cond_limit=COND_LIMIT, tol=1e-13, max_iter=25):
        super().__init__(params, backend, cond_limit)
        self.tol, self.max_iter = tol, max_iter
        self._guess = None
        self._last_q = self._last_J = None

    def reset(self, x0=None):
        """Forget the tracker's warm start; with a pose x0, restart it on x0's branch of the closed-form IK."""
        self._guess = None
        if x0 is not None:
            self.initial_state(x0)

    def initial_state(self, x0, xdot0=None):
        """Leg lengths and rates of the pose x0 (closed-form IK) and the tracker started on that branch."""
        x0, xdot0 = self._initial_arguments(x0, xdot0)
        theta, phi, psi = ik(self.params, x0)
        self._guess = np.concatenate([phi, psi])
        ldot = np.zeros(6)
        if xdot0 is not None:
            ldot = ik_velocity(self.params, x0, xdot0)[0]
        return np.concatenate([theta, ldot])

    def configuration(self, l, t=None):
        """q = (phi, psi, l) with the passive angles from Newton-Raphson (tol 1e-13, max_iter 25)."""
        if self._guess is None:
            raise RuntimeError("call initial_state() first: the tracker needs the branch to follow")
        q = np.empty(18)
        q[LENGTHS] = l

        def residual(phi):
            q[PASSIVE] = phi
            eta, J = self.model.constraints(q, self.p)
            self._last_q, self._last_J = q.copy(), J
            return eta, J[:, PASSIVE]

        try:
            phi, _, _ = newton(residual, self._guess, tol=self.tol, max_iter=self.max_iter,
                               cond_limit=self.cond_limit, context=_where(t))
        except SingularityError as exc:
            raise _with_time(exc, t, None, matrix="J_eta,phi",
                             prefix="root tracking (J_eta,phi = d eta/d(phi, psi)): ") from None
        self._guess = phi
        q[PASSIVE] = phi                    # newton's last residual call was at the returned solution
        return q.copy()

    def expand(self, y, t=None):
        """(q, qdot, (J_q,theta, solve)) at the state y = (l, ldot)."""
        q = self.configuration(y[:6], t)
        basis = self.actuator_basis(self._last_J, t)
        return q, basis[0] @ y[6:], basis

    def _accelerations(self, t, y, forces=None):
        try:
            q, qd, factored = self.expand(y, t)
            u = self.forces if forces is None else forces
            T = self.model.evaluate(q, qd, u, self.p)
            Mx, bx, S, c = self.projection.reduce(T.M, T.h, T.G, T.J, T.gamma, T.Q, _where(t), self.cond_limit,
                                                  factored)
            ldd = solve_spd(Mx, bx, _where(t))
        except SingularityError as exc:
            raise self._at_singularity(exc, t, y) from None
        return ldd, q, qd, S @ ldd + c, T

    def _at_singularity(self, exc, t, y):
        """A singular stop, with det and condition number of J_eta,phi where it happened (the last
        configuration the tracker evaluated) in the message and as ``jacobian_det``/``jacobian_cond``."""
        err = _with_time(exc, t, y)
        if self._last_J is not None:
            Jp = self._last_J[:, PASSIVE]
            det = float(np.linalg.det(Jp))
            try:
                cond = condition_number(Jp)
            except np.linalg.LinAlgError:
                cond = math.inf
            if err.matrix != "J_eta,phi":
                err = SingularityError(f"{err}; there J_eta,phi = d eta/d(phi, psi) has condition number "
                                       f"{cond:.3g} and det = {det:.3g} (the actuator-space mapping degenerates "
                                       "at the gain-type singularity)", matrix=err.matrix, cond=err.cond,
                                       det=err.det, time=err.time, state=err.state)
            err.jacobian_det, err.jacobian_cond = det, cond
            err.configuration = self._last_q
        return err

    def jacobian_det(self, l, t=None):
        """det(J_eta,phi) at leg lengths l (tracked from the current guess): the thesis reports 3.44e-9 at its stop."""
        return self.passive_jacobian(self.configuration(l, t))[0]


class Task(_Driven, _Classical):
    """Task space through the configuration space (thesis Sec. 2.5/4.4, companion [TSK]): state (x, xdot).

    At every call the closed-form IK gives q; qdot = S xdot with S = J_q,theta J_theta,x, and
    qdd = S xddot + c with c = J_q,theta (dJ_theta,x/dt) xdot + [-J_eta,phi^-1 gamma; 0]. J_q,theta needs
    J_eta,phi^-1, so at the actuator space's singular pose J_q,theta grows without bound while J_theta,x
    loses rank; their product (the IK Jacobian dq/dx) stays bounded, and the run only stops if
    J_eta,phi's condition number exceeds ``cond_limit`` at an evaluated state (in the thesis's free fall
    it passes the pose, whose condition numbers stay below 1e5).
    """

    name = "task"

    def _tracked(self):
        if self._c is None and self.model.kernel.kind == "c":
            self._c = mapped(self.model, task_map_kernel(self.model), 6, self.p, _stroke_values(self.params))
        return self._c

    def initial_state(self, x0, xdot0=None):
        x0, xdot0 = self._initial_arguments(x0, xdot0)
        return np.concatenate([x0, np.zeros(6) if xdot0 is None else xdot0])

    def configuration(self, x, t=None):
        theta, phi, psi = ik(self.params, x)
        return np.concatenate([phi, psi, theta])

    def expand(self, y, t=None):
        """(q, qdot, (S, J_q,theta, solve)) at the state y = (x, xdot)."""
        x = np.asarray(y[:6], dtype=float)
        q = self.configuration(x, t)
        _, J = self.model.constraints(q, self.p)
        Sq, solve = self.actuator_basis(J, t)
        S = Sq @ leg_jacobian(self.params, x)
        return q, S @ y[6:], (S, Sq, solve)

    def bias(self, y, gamma, factored):
        """c in qdd = S xdd + c: J_q,theta lddot_bias + [-J_eta,phi^-1 gamma; 0], with the leg-length bias
        lddot_bias = (dJ_theta,x/dt) xdot = the closed-form leg accelerations at xddot = 0."""
        _, Sq, solve = factored
        x, xd = np.asarray(y[:6], dtype=float), np.asarray(y[6:], dtype=float)
        lbias = ik_acceleration(self.params, x, xd, np.zeros(6))[0]
        c = Sq @ lbias
        c[PASSIVE] -= solve(gamma)
        return c

    def _accelerations(self, t, y, forces=None):
        q, qd, factored = self.expand(y, t)
        u = self.forces if forces is None else forces
        T = self.model.evaluate(q, qd, u, self.p)
        S = factored[0]
        c = self.bias(y, T.gamma, factored)
        f = T.Q - T.h - T.G
        Mx = S.T @ T.M @ S
        bx = S.T @ (f - T.M @ c)
        xdd = solve_spd(Mx, bx, _where(t))
        return xdd, q, qd, S @ xdd + c, T


def _stroke_values(params):
    return np.array(params.stroke if params.stroke is not None else (-np.inf, np.inf), dtype=float)


_TASK_MAPS = {}     # (content key of the map, backend) -> its kernel (or None)


def task_map_kernel(model: ConfigurationModel):
    """The generated closed-form map of the task space (x, xd, p, stroke) -> q, S = dq/dx, c = (dS/dt) xd and the
    IK's guards, from the symbolic IK of the legs (:func:`pmdyn.mechanisms.srspm.description.inverse_kinematics`; c by
    forward-mode jets along its expression graph, :func:`pmdyn.symbolic.inverse.jets`). None without C."""
    from .specification import SPEC

    slot = ["classical-task-map", model.key, model.kernel.kind]
    memo = tuple(slot)
    if memo not in _TASK_MAPS:
        rec = manifest.lookup(SPEC, slot)       # the warm path: the cached kernel without its symbolic key
        kern = None if rec is None else cache.load_cached(rec["entry"], Kernel)
        if kern is not None:
            _TASK_MAPS[memo] = kern if kern.address is not None else None
            return _TASK_MAPS[memo]
    content = keys.key("classical-task-map", [model.key, keys.ik_fingerprint(inverse_kinematics),
                                              list(stroke_symbols())], generators=(__name__, "pmdyn.symbolic.inverse"))
    key = memo
    if key not in _TASK_MAPS:
        mech = model.mechanism
        x = list(sp.symbols("x y z c1 c2 c3", real=True))
        xd = [sp.Symbol(f"{s.name}_d", real=True) for s in x]
        memo = {}

        def outputs():
            values, guards = inverse_kinematics()
            exprs = [values[c] for c in mech.coordinates]
            defs, vals, _, seconds = jets(exprs, x, xd, [sp.Integer(0)] * len(x), prefix="_tm")
            memo["defs"] = defs
            S = sp.Matrix(exprs).jacobian(x)
            return [("q", sp.Matrix(vals), False), ("S", S, False), ("c", sp.Matrix(seconds), False),
                    ("guard", sp.Matrix([e for _, _, e in guards]), False)]

        kern = generate(content, "srspm-classical-task-map", [("x", x), ("xd", xd), ("p", mech.parameters),
                                                     ("lim", list(stroke_symbols()))],
                        outputs, model.kernel.kind, prologue=lambda: memo["defs"])
        manifest.record(SPEC, slot, {"entry": kern.entry.name})
        _TASK_MAPS[key] = kern if kern.address is not None else None
    return _TASK_MAPS[key]


#: The classical formulations by method name, to be merged into pmdyn.mechanisms.srspm.specification.FORMULATIONS.
CLASSICAL = {"configuration": Configuration, "actuator": Actuator, "task": Task}
