"""A mechanism's dynamics as generated numerics: the fast path (one jointly CSE'd kernel) and the
reference path (plain sympy -> numpy, no CSE), which the tests compare.

The cache key is the content hash of the *description*, the derivation options and the deriving modules' source
(:mod:`pmdyn.codegen.keys`), so on a cache hit
the symbolic derivation is skipped entirely; it runs (lazily) only for generation or the reference path.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from ..lazy import sympy as sp

from ..description.mechanism import Mechanism, parameter_vector
from ..symbolic.lagrange import Dynamics, derive
from . import cache, keys
from .kernel import Kernel, generate


@dataclass
class Terms:
    """Numeric coefficients at one state: M qdd + h + G = Q + J^T lambda, J qdd + gamma = 0."""

    M: np.ndarray
    h: np.ndarray
    G: np.ndarray
    Q: np.ndarray
    J: np.ndarray
    gamma: np.ndarray


class Model:
    """Generated numerics of a :class:`~pmdyn.description.Mechanism`.

    Parameters
    ----------
    mechanism : the description
    angular : angular-velocity Jacobian method of the derivation ("rotation" or "three_point")
    backend : "auto" (C if a compiler exists, else Python), "c" or "python"; default $PMDYN_BACKEND or auto
    """

    def __init__(self, mechanism: Mechanism, angular="rotation", backend=None):
        self.__dict__["mechanism"] = mechanism
        self.angular = angular
        #: the content key of the derivation (:func:`pmdyn.codegen.keys.key`): the description's fingerprint, the
        #: options and the source of the deriving modules (this class's module and the Lagrangian engine)
        self.key = keys.key("model", [mechanism.fingerprint(), angular], generators=(
            type(self), __name__, "pmdyn.symbolic.lagrange", "pmdyn.description.mechanism"))
        m = mechanism
        q, qd, u, p = m.coordinates, m.speeds(), m.inputs, m.parameters
        self.kernel = generate(self.key, f"{m.name}-dynamics", [("q", q), ("qd", qd), ("u", u), ("p", p)],
                               self.dynamics_outputs, backend)
        self.energy_kernel = generate(self.key, f"{m.name}-energy", [("q", q), ("qd", qd), ("p", p)],
                                      lambda: [("T", sp.Matrix([self.dynamics.T]), False),
                                               ("V", sp.Matrix([self.dynamics.V]), False)], backend)
        self.constraint_kernel = generate(self.key, f"{m.name}-constraints", [("q", q), ("p", p)],
                                          lambda: [("eta", self.dynamics.eta, False),
                                                   ("J", self.dynamics.J, False)], backend)
        #: what loading the model needs of its description (:meth:`record`, :meth:`load`)
        self.name, self.coordinate_names = m.name, [c.name for c in m.coordinates]
        self.parameter_names, self.n_inputs = [p.name for p in m.parameters], len(m.inputs)
        self.n, self.k = m.n, m.k
        self._ready()

    def _ready(self):
        b = self.kernel.blocks
        self._bM, self._bh, self._bG, self._bQ, self._bg = (b[k] for k in ("M", "h", "G", "Q", "gamma"))
        self._bJ = self.constraint_kernel.blocks["J"]
        self._zero_inputs = np.zeros(self.n_inputs)

    _KERNELS = ("kernel", "energy_kernel", "constraint_kernel")

    def record(self) -> dict:
        """What :meth:`load` needs to load this model again without its description: the content key, the
        cache entries of its kernels (their on-disk keys), its name and the names and sizes of its coordinates,
        parameters and inputs (JSON)."""
        return dict(key=self.key, angular=self.angular, name=self.name, n=self.n, k=self.k,
                    coordinates=self.coordinate_names,
                    parameters=self.parameter_names, inputs=self.n_inputs,
                    kernels={k: getattr(self, k).entry.name for k in self._KERNELS})

    @classmethod
    def load(cls, record: dict, mechanism):
        """The model of a :meth:`record` from its cached kernels, or None if one of them is not in the cache
        (or does not load): nothing is derived and sympy is not imported. ``mechanism()`` builds the description,
        called only where it is needed (the symbolic derivation, the reference path)."""
        kernels = {}
        for attr in cls._KERNELS:
            kern = cache.load_cached(record["kernels"][attr], Kernel)
            if kern is None:
                return None
            kernels[attr] = kern
        self = cls.__new__(cls)
        self._build_mechanism = mechanism
        self.angular, self.key, self.name = record["angular"], record["key"], record["name"]
        self.coordinate_names, self.parameter_names = list(record["coordinates"]), list(record["parameters"])
        self.n_inputs, self.n, self.k = int(record["inputs"]), int(record["n"]), int(record["k"])
        for attr, kern in kernels.items():
            setattr(self, attr, kern)
        self._ready()
        return self

    @cached_property
    def mechanism(self) -> Mechanism:
        """The description (a loaded model builds it on first use)."""
        return self._build_mechanism()

    # -- symbolic ----------------------------------------------------------------------------------
    @cached_property
    def dynamics(self) -> Dynamics:
        """The symbolic derivation (computed on first use)."""
        return derive(self.mechanism, angular=self.angular)

    def dynamics_outputs(self):
        """The dynamics kernel's outputs [("M", M, True), ("h", h, False), ("G", ...), ("Q", ...), ("gamma", ...)]
        (symbolic; J_eta is in the constraint kernel)."""
        # J_eta lives in the constraint kernel only: the dynamics kernel is evaluated where J is already known
        d = self.dynamics
        return [("M", d.M, True), ("h", d.h, False), ("G", d.G, False), ("Q", d.Q, False),
                ("gamma", d.gamma, False)]

    _dynamics_outputs = dynamics_outputs

    def parameters(self, values):
        """The run-time parameter vector from a mapping {symbol or name: value}."""
        return parameter_vector(self.name, self.parameter_names, values)

    # -- fast path ---------------------------------------------------------------------------------
    def evaluate(self, q, qd, u, p):
        """All coefficients at (q, qd) under the inputs u (None: zero) as dense arrays (:class:`Terms`).

        The arguments follow the package's order (:mod:`pmdyn`): state, inputs, parameters, as the kernel's."""
        flat = self.kernel(q, qd, self._zero_inputs if u is None else u, p)
        J = self._bJ.dense(self.constraint_kernel(q, p))
        return Terms(self._bM.dense(flat), self._bh.dense(flat)[:, 0], self._bG.dense(flat)[:, 0],
                     self._bQ.dense(flat)[:, 0], J, self._bg.dense(flat)[:, 0])

    def energy(self, q, qd, p):
        """(T, V): kinetic and potential energy (J)."""
        flat = self.energy_kernel(q, qd, p)
        return float(flat[0]) if flat.size > 0 else 0.0, float(flat[1]) if flat.size > 1 else 0.0

    def constraints(self, q, p):
        """(eta, J_eta) at q."""
        flat = self.constraint_kernel(q, p)
        b = self.constraint_kernel.blocks
        return b["eta"].dense(flat)[:, 0], b["J"].dense(flat)

    # -- reference path ----------------------------------------------------------------------------
    @cached_property
    def _reference_functions(self):
        d = self.dynamics
        m = self.mechanism
        args = [list(m.coordinates), list(m.speeds()), list(m.inputs), list(m.parameters)]
        return {name: sp.lambdify(args, mat, modules="numpy", cse=False)
                for name, mat in [("M", d.M), ("h", d.h), ("G", d.G), ("Q", d.Q), ("J", d.J),
                                  ("gamma", d.gamma), ("eta", d.eta), ("T", d.T), ("V", d.V)]}

    def reference(self, q, qd, u, p):
        """The same coefficients from the plain symbolic expressions (no CSE, no generated code)."""
        f = self._reference_functions
        args = (list(q), list(qd), list(self._zero_inputs if u is None else u), list(p))

        def arr(name, shape):
            return np.array(f[name](*args), dtype=float).reshape(shape)

        n, k = self.n, self.k
        return Terms(arr("M", (n, n)), arr("h", (n,)), arr("G", (n,)), arr("Q", (n,)), arr("J", (k, n)),
                     arr("gamma", (k,)))

    def reference_energy(self, q, qd, p):
        f = self._reference_functions
        args = (list(q), list(qd), [], list(p))
        return float(f["T"](*args)), float(f["V"](*args))
