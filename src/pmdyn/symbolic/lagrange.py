"""The Lagrangian engine: from a :class:`~pmdyn.description.Mechanism` to the coefficients of

    M(q) qddot + h(q, qdot) + G(q) = Q(q, qdot, u) + J_eta(q)^T lambda,      J_eta qddot + gamma(q, qdot) = 0

(thesis Eqs. 2.4 and 2.5). M is assembled body by body from the body Jacobians,
M = sum(m Jv^T Jv + Jw^T I Jw), with Jw the *body-frame* angular-velocity Jacobian (R^T dR/dq)^vee.
The Coriolis/centripetal vector h is formed in body-Jacobian form,

    h = sum( m Jv^T (dJv/dt qdot) + Jw^T (I (dJw/dt qdot) + w x I w) ),

which equals C(q, qdot) qdot of the Christoffel form (thesis Eq. 4.6) without ever building the
n x n x n tensor of partial derivatives of M. The Christoffel form is kept for small systems and for the
expression-size comparisons of the thesis's Tables 4.1, 4.2 and 5.1.

The bodies are taken in groups that share coordinates (a leg of a parallel manipulator: the bodies its own
coordinates move), each on its own coordinates only, and each distinct group once: the legs of a symmetric
mechanism are one group renamed (their coordinates, speeds and parameters), so the first leg's result is
renamed for the others -- the same expressions a derivation of each leg gives.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..lazy import sympy as sp

from ..description.mechanism import Body, Mechanism
from ..description.rotations import vee
from ..errors import ParameterError


def _is_sin_power(x):
    return x.is_Pow and isinstance(x.base, sp.sin) and x.exp.is_Integer and x.exp >= 2


def _reduce_sin_power(x):
    a, k = x.base.args[0], int(x.exp)
    return (1 - sp.cos(a) ** 2) ** (k // 2) * sp.sin(a) ** (k % 2)


def reduce_trig(e):
    """Reduce a polynomial in sines and cosines modulo sin^2 + cos^2 = 1 (every sine to power <= 1).

    A canonical form, so identically equal entries become equal, and much cheaper than ``trigsimp``.
    """
    e = sp.expand(e)
    if e.has(sp.sin):
        e = sp.expand(e.replace(_is_sin_power, _reduce_sin_power))
    return e


def has_denominator(e) -> bool:
    """Whether an expression has a negative power (a denominator) anywhere.

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> has_denominator(x + 1 / (x + 1)), has_denominator(x ** 2)
    (True, False)
    """
    return any(isinstance(a, sp.Pow) and a.exp.is_negative for a in sp.preorder_traversal(e))


def simplify_entry(e):
    """Cheap, predictable simplification of one entry: trigonometric reduction (sin^2 + cos^2 = 1),
    rational cancelling, then collecting; the smaller of the result and the input is returned.

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> simplify_entry(sp.sin(x) ** 2 + sp.cos(x) ** 2 + x)
    x + 1
    """
    e = sp.sympify(e)
    if e.is_number or e == 0:
        return e
    s = e
    if s.has(sp.sin, sp.cos):
        s = reduce_trig(s)
        s = sp.factor_terms(sp.collect(s, sorted(s.atoms(sp.cos, sp.sin), key=sp.default_sort_key)))
    if has_denominator(s):
        # factor() (Wang's algorithm) draws random evaluation points from sympy's generator, whose state is
        # whatever earlier code left: its result is unique, but its time is not, and some draws take minutes.
        # A fixed seed makes the time reproducible.
        from sympy.core import random as sympy_random
        sympy_random.seed(0)
        s = sp.factor(sp.cancel(sp.together(s)))
    return s if sp.count_ops(s) <= sp.count_ops(e) else e


def linear_jacobian(body: Body, q):
    """Jv = d(position)/dq, 3 x n.

    Examples
    --------
    >>> import sympy as sp
    >>> from pmdyn.description import Body, rot_z
    >>> th, l = sp.symbols("theta l")
    >>> bob = Body("bob", 1, sp.zeros(3), l * sp.Matrix([sp.cos(th), sp.sin(th), 0]), rot_z(th))
    >>> linear_jacobian(bob, [th]).T.tolist()
    [[-l*sin(theta), l*cos(theta), 0]]
    """
    return sp.Matrix(body.position).jacobian(list(q))


def angular_jacobian(body: Body, q, method="rotation"):
    """Body-frame angular-velocity Jacobian Jw (3 x n): omega_body = Jw qdot.

    ``method="rotation"``: the columns are (R^T dR/dq_k)^vee (thesis Sec. 5.1).
    ``method="three_point"``: from the velocities of three non-collinear body points (thesis Sec. 3.2,
    after Angeles): with P the matrix of the points relative to their centroid, dP = Omega P and
    vect(dP) = D omega with D = (tr(P) I - P)/2, so omega_world = D^-1 vect(dP); rotated into the body frame.

    Examples
    --------
    >>> import sympy as sp
    >>> from pmdyn.description import Body, rot_z
    >>> th = sp.Symbol("theta")
    >>> bob = Body("bob", 1, sp.zeros(3), sp.zeros(3, 1), rot_z(th))
    >>> angular_jacobian(bob, [th]).T.tolist()            # a turn about z
    [[0, 0, 1]]
    """
    q = list(q)
    R = sp.Matrix(body.rotation)
    cols = []
    if method == "rotation":
        for qk in q:
            if qk not in R.free_symbols:
                cols.append(sp.zeros(3, 1))
                continue
            W = R.T * R.diff(qk)
            cols.append(vee(W).applyfunc(simplify_entry))
    elif method == "three_point":
        pts = body.points if body.points is not None else sp.eye(3)
        local = sp.Matrix(pts) - sp.Matrix(pts) * sp.ones(3, 1) * sp.ones(1, 3) / 3   # relative to centroid
        P = R * local
        D = (P.trace() * sp.eye(3) - P) / 2
        # left as derived (no simplification): its size is what the thesis's comparison is about, and
        # simplifying the adjugate of a trigonometric 3x3 matrix costs minutes
        Dinv = D.adjugate() / D.det(method="berkowitz")
        for qk in q:
            if qk not in R.free_symbols:
                cols.append(sp.zeros(3, 1))
                continue
            dP = P.diff(qk)
            vect = vee((dP - dP.T) / 2)
            cols.append(R.T * Dinv * vect)
    else:
        raise ParameterError(f"unknown angular-velocity method {method!r} (use 'rotation' or 'three_point')")
    return sp.Matrix.hstack(*cols) if cols else sp.zeros(3, 0)


def time_derivative_times(vec, q, qd):
    """(d vec / dt) for vec = vec(q, qd) linear in qd: (d vec/dq) qd. Here used for (dJ/dt) qd = d(J qd)/dq qd."""
    return sp.Matrix(vec).jacobian(list(q)) * sp.Matrix(qd)


_time_derivative_times = time_derivative_times


def acceleration_bias(exprs, q, qd):
    """The second time derivative of f(q) at qddot = 0, d^2 f/dt^2 = qd^T (d^2 f/dq^2) qd, for each f in exprs.

    For the constraints this is gamma = (dJ/dt) qd. It is formed by forward-mode differentiation along the
    common-subexpression graph of f: every intermediate w = g(q, w') gets wdot and wddot by the chain rule
    from those of its arguments, so a shared factor (e.g. a rotation matrix applied to six vertices) is
    differentiated once instead of once per use. Same value as ``d(J qd)/dq qd`` (tested), 3-4x smaller
    after CSE for the SRSPM. Returns a Matrix of expressions in q and qd.
    """
    q, qd = list(q), list(qd)
    subs, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("_bias_w"), order="canonical")
    first, second = {}, {}          # intermediate symbol -> symbol of its first / second time derivative
    defs = []

    def dt(f):
        # total time derivative at qddot = 0 of an expression in q, qd, intermediates and their derivatives
        out = sp.Integer(0)
        for a, b in zip(q, qd):
            if f.has(a):
                out += sp.diff(f, a) * b
        for s in f.free_symbols:
            rate = first.get(s, second.get(s))
            if rate is not None:
                out += sp.diff(f, s) * rate
        return out

    for w, f in subs:
        w1, w2 = sp.Dummy(w.name + "_1"), sp.Dummy(w.name + "_2")
        f1 = dt(f)
        first[w] = w1
        f2 = dt(f1)                      # uses first[w] only through f1's own terms, never w itself
        second[w1] = w2
        defs += [(w, f), (w1, f1), (w2, f2)]
    out = [dt(dt(r)) for r in reduced]
    # substitute back in one pass: each definition uses only earlier ones, so resolving them in order leaves
    # every one free of intermediates (one xreplace per definition instead of one per definition and output)
    resolved = {}
    for w, f in defs:
        resolved[w] = f.xreplace(resolved)
    return sp.Matrix([e.xreplace(resolved) for e in out])


def _cse_cost(exprs):
    """Operation count of a set of expressions after joint common-subexpression elimination."""
    exprs = [e for e in exprs if e != 0]
    if not exprs:
        return 0
    subs, res = sp.cse(exprs, order="none")
    return sum(sp.count_ops(e) for _, e in subs) + sum(sp.count_ops(e) for e in res)


@dataclass
class Dynamics:
    """The symbolic coefficients of a mechanism (dense sympy matrices; zero entries are exact zeros).

    Examples
    --------
    >>> import sympy as sp
    >>> from pmdyn.description import Body, Mechanism, rot_y
    >>> th, m, g = sp.symbols("theta m g")
    >>> bob = Body("bob", m, sp.zeros(3), sp.Matrix([sp.sin(th), 0, -sp.cos(th)]), rot_y(th))
    >>> d = derive(Mechanism("pendulum", (th,), (bob,), sp.Matrix([0, 0, -g])))
    >>> type(d).__name__, d.V
    ('Dynamics', -g*m*cos(theta))
    """

    mechanism: Mechanism
    q: tuple
    qd: tuple
    M: sp.Matrix          # n x n mass matrix
    h: sp.Matrix          # n Coriolis/centripetal vector, = C(q, qd) qd
    G: sp.Matrix          # n gravity vector dV/dq
    Q: sp.Matrix          # n applied generalised forces
    J: sp.Matrix          # k x n constraint Jacobian d eta / dq
    gamma: sp.Matrix      # k acceleration bias (dJ/dt) qd
    eta: sp.Matrix        # k constraints
    T: sp.Expr            # kinetic energy
    V: sp.Expr            # potential energy
    Jv: dict              # body name -> 3 x n linear Jacobian
    Jw: dict              # body name -> 3 x n body-frame angular Jacobian


def derive(mech: Mechanism, angular="rotation", simplify_mass=True) -> Dynamics:
    """Derive M, h, G, Q, J_eta, gamma, T and V of a mechanism.

    The bodies fall into groups that share coordinates (a leg: the bodies moved by that leg's coordinates).
    A group's contributions -- its block of M, its part of h and G, T and V -- are derived on its own
    coordinates only, and once per distinct form: a group that is another one with its coordinates, speeds
    and parameters renamed (the legs of a parallel manipulator) gets the first one's result, renamed.

    Parameters
    ----------
    angular : "rotation" or "three_point", the angular-velocity Jacobian method
    simplify_mass : apply :func:`simplify_entry` to each entry of M and to each body's contribution to h
        (small expressions by construction)

    Examples
    --------
    >>> import sympy as sp
    >>> from pmdyn.description import Body, Mechanism, rot_y
    >>> th, m, g, l = sp.symbols("theta m g l")
    >>> bob = Body("bob", m, sp.zeros(3), l * sp.Matrix([sp.sin(th), 0, -sp.cos(th)]), rot_y(th))
    >>> d = derive(Mechanism("pendulum", (th,), (bob,), sp.Matrix([0, 0, -g])))
    >>> d.M[0, 0], d.G[0]
    (l**2*m, g*l*m*sin(theta))
    """
    q = mech.coordinates
    qd = mech.speeds()
    n = len(q)
    M = sp.zeros(n, n)
    h = sp.zeros(n, 1)
    G = sp.zeros(n, 1)
    T = sp.Integer(0)
    V = sp.Integer(0)
    g = sp.Matrix(mech.gravity)
    Jvs, Jws = {}, {}
    derived = {}                  # canonical form of a group -> (its renaming to placeholders, its contributions)
    for cols, bodies in body_groups(mech.bodies, q):
        qs, qds = [q[k] for k in cols], [qd[k] for k in cols]
        form, canon = canonical_group(bodies, qs, qds, g.free_symbols)
        if form in derived:
            first, part = derived[form]
            back = {ph: s for s, ph in canon.items()}
            part = part.renamed({s: back[ph] for s, ph in first.items()}, [b.name for b in bodies])
        else:
            part = _derive_group(bodies, qs, qds, g, angular, simplify_mass)
            derived[form] = (canon, part)
        for i, ci in enumerate(cols):
            h[ci] += part.h[i]
            G[ci] += part.G[i]
            for j, cj in enumerate(cols):
                M[ci, cj] += part.M[i, j]
        T += part.T
        V += part.V
        for name in part.Jv:
            Jvs[name], Jws[name] = _widen(part.Jv[name], cols, n), _widen(part.Jw[name], cols, n)
    eta = sp.Matrix(mech.constraints)
    if eta.shape[0]:
        J = eta.jacobian(list(q))
        gamma = acceleration_bias(eta, q, qd)
    else:
        J = sp.zeros(0, n)
        gamma = sp.zeros(0, 1)
    return Dynamics(mech, q, qd, M, h, G, sp.Matrix(mech.forces), J, gamma, eta, T, V, Jvs, Jws)


def body_groups(bodies, q):
    """The bodies in groups that share coordinates (connected through common coordinates), each with the
    indices of its coordinates in ``q`` (ascending); groups in the order of their first body.

    Examples
    --------
    >>> import sympy as sp
    >>> from pmdyn.description import Body, rot_z
    >>> a, b = sp.symbols("a b")
    >>> arm = lambda name, th: Body(name, 1, sp.zeros(3), sp.Matrix([sp.cos(th), sp.sin(th), 0]), rot_z(th))
    >>> [(cols, [x.name for x in group]) for cols, group in body_groups([arm("A", a), arm("B", b), arm("C", a)], [a, b])]
    [((0,), ['A', 'C']), ((1,), ['B'])]
    """
    index = {s: k for k, s in enumerate(q)}
    groups = []                    # [set of coordinate indices, list of bodies]
    for body in bodies:
        deps = {index[s] for s in _body_symbols(body) if s in index}
        joined = [gr for gr in groups if gr[0] & deps]
        merged = [deps, []]
        for gr in joined:
            merged[0] |= gr[0]
            merged[1] += gr[1]
            groups.remove(gr)
        merged[1].append(body)
        groups.append(merged)
    order = {id(b): k for k, b in enumerate(bodies)}
    groups.sort(key=lambda gr: min(order[id(b)] for b in gr[1]))
    return [(tuple(sorted(cols)), sorted(group, key=lambda b: order[id(b)])) for cols, group in groups]


def _body_symbols(body):
    out = set(body.mass.free_symbols) | body.inertia.free_symbols | body.position.free_symbols
    out |= body.rotation.free_symbols
    if body.points is not None:
        out |= body.points.free_symbols
    return out


def canonical_group(bodies, qs, qds, fixed=()):
    """A group of bodies with its coordinates, speeds and parameters renamed to placeholders.

    Coordinates and speeds become ``_q0, _q1, ...`` and ``_qd0, ...`` in the order given, the other symbols
    (parameters; those in ``fixed`` excepted) ``_p0, _p1, ...`` in sorted order; each placeholder keeps its
    symbol's assumptions. Returns ``(form, renaming)``: two groups with equal forms have the same dynamics up
    to renaming (the form is the renamed bodies themselves, so equal forms are equal expressions).
    """
    def placeholder(name, s):
        return sp.Symbol(name, **s.assumptions0)

    canon = {s: placeholder(f"_q{k}", s) for k, s in enumerate(qs)}
    canon.update({s: placeholder(f"_qd{k}", s) for k, s in enumerate(qds)})
    fixed = set(fixed)
    params = set().union(*(_body_symbols(b) for b in bodies)) - set(qs) - fixed
    canon.update({s: placeholder(f"_p{k}", s) for k, s in enumerate(sorted(params, key=sp.default_sort_key))})
    form = []
    for b in bodies:
        parts = [sp.ImmutableMatrix([b.mass]), b.inertia, b.position, b.rotation]
        if b.points is not None:
            parts.append(b.points)
        form.append(tuple(x.xreplace(canon) for x in parts) + (b.points is None,))
    return tuple(form), canon


@dataclass
class _GroupPart:
    """What a group of bodies contributes, on its own coordinates (k of them)."""

    M: sp.Matrix       # k x k
    h: sp.Matrix       # k
    G: sp.Matrix       # k
    T: sp.Expr
    V: sp.Expr
    Jv: dict           # body name -> 3 x k
    Jw: dict

    def renamed(self, rep, names):
        """The same contributions with the symbols replaced by ``rep`` and the bodies named ``names``."""
        def r(x):
            return x.xreplace(rep)
        return _GroupPart(r(self.M), r(self.h), r(self.G), r(self.T), r(self.V),
                          {new: r(J) for new, J in zip(names, self.Jv.values())},
                          {new: r(J) for new, J in zip(names, self.Jw.values())})


def _widen(J, cols, n):
    out = sp.zeros(J.shape[0], n)
    for j, c in enumerate(cols):
        out[:, c] = J[:, j]
    return out


def _derive_group(bodies, q, qd, g, angular, simplify_mass) -> _GroupPart:
    k = len(q)
    qdv = sp.Matrix(qd)
    M, h, G = sp.zeros(k, k), sp.zeros(k, 1), sp.zeros(k, 1)
    T = V = sp.Integer(0)
    Jvs, Jws = {}, {}
    for body in bodies:
        m, I = body.mass, sp.Matrix(body.inertia)
        V += -m * (g.T * sp.Matrix(body.position))[0]
        if not k:
            Jvs[body.name], Jws[body.name] = sp.zeros(3, 0), sp.zeros(3, 0)
            continue
        Jv = linear_jacobian(body, q)
        Jw = angular_jacobian(body, q, angular)
        Jvs[body.name], Jws[body.name] = Jv, Jw
        M += m * Jv.T * Jv + Jw.T * I * Jw
        v = Jv * qdv
        w = Jw * qdv
        a_bias = _time_derivative_times(v, q, qd)
        alpha_bias = _time_derivative_times(w, q, qd)
        if simplify_mass:
            a_bias, alpha_bias = a_bias.applyfunc(simplify_entry), alpha_bias.applyfunc(simplify_entry)
        Iw = I * w
        hb = m * Jv.T * a_bias + Jw.T * (I * alpha_bias + w.cross(Iw))
        if simplify_mass:
            # each body touches few coordinates: simplifying its own contribution is cheap, but expanding
            # can undo the structure (w x I w) that CSE shares; keep the form that is smaller after CSE.
            # An entry with a denominator is kept as derived: brought over one denominator it loses that
            # structure (the SRSPM platform's: 804 operations after CSE against 106 as derived), at the
            # cost of a multivariate factorisation
            hs = hb.applyfunc(lambda e: e if has_denominator(e) else simplify_entry(e))
            hb = hs if _cse_cost(hs) <= _cse_cost(hb) else hb
        h += hb
        G += -m * Jv.T * g
        T += (m * (v.T * v)[0] + (w.T * Iw)[0]) / 2
    if simplify_mass:
        M = M.applyfunc(simplify_entry)
    return _GroupPart(M, h, G, T, V, Jvs, Jws)


def christoffel_coriolis(M, q, qd):
    """The Coriolis matrix of thesis Eq. 4.6: C_ij = 1/2 sum_k (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k.

    Builds all n^3 partial derivatives of M: use it for small systems and for size comparisons only.

    Examples
    --------
    >>> import sympy as sp
    >>> q, qd = sp.symbols("q qd")
    >>> christoffel_coriolis(sp.Matrix([[q ** 2]]), [q], [qd])
    Matrix([[q*qd]])
    """
    q = list(q)
    n = len(q)
    dM = [M.diff(qk) for qk in q]
    C = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = sum(((dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) / 2 * qd[k] for k in range(n)), sp.Integer(0))
    return C


def mass_matrix_rate(M, q, qd):
    """dM/dt = sum_k dM/dq_k qd_k.

    Examples
    --------
    >>> import sympy as sp
    >>> q, qd = sp.symbols("q qd")
    >>> mass_matrix_rate(sp.Matrix([[q ** 2]]), [q], [qd])
    Matrix([[2*q*qd]])
    """
    return sum((M.diff(qk) * qdk for qk, qdk in zip(q, qd)), sp.zeros(*M.shape))


def count_ops(exprs):
    """Total operation count of a collection of expressions (sympy's count_ops, visual=False).

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> count_ops([x + y, x * y * 2])
    3
    """
    return int(sum(sp.count_ops(e) for e in exprs))
