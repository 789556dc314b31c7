"""Inverse dynamics of a platform mechanism organised around the platform's twist and wrench.

:mod:`pmdyn.symbolic.inverse` reduces the extended-space equations ``tau = M qdd + h + G = J^T lambda + B u``
to the pose coordinates x directly: the rates of the leg coordinates are forward-mode derivatives of the
closed-form IK *in x*, and the projection multiplies every leg's multipliers by the pose columns of
``J_eta`` (derivatives of the rotation matrix in the Cayley parameters, once per leg). This module
derives the same inputs u by virtual work with the platform's twist (v, omega) as the independent virtual
motion, the organisation of Newton-Euler algorithms such as Khalil and Guegan's:

1. the platform's twist and its rate, ``(v, omega) = T(x) xdot`` and its derivative, from the platform body's
   position and rotation; its wrench about the centre of mass, ``F = m (a - g)``,
   ``N = R (I alpha_b + omega_b x I omega_b)``;
2. per leg, the tip ``e(x)`` of the constraint ``eta = f(y) - e(x)`` (a point of the platform,
   ``e = p + r`` with ``r = R s``), its velocity ``v + omega x r`` and acceleration ``a + K r``
   (``K = [alpha]x + [omega]x^2``, once for the platform); the leg vector replaces the pose in the closed-form
   IK (whose sines and cosines become intermediates), and the leg's rates are ``yd = J_y^-1 ed`` and
   ``ydd = J_y^-1 edd - J_y^-1 Jd_y yd`` with ``J_y = df/dy`` (``J_y^-1 = D^-1 J_y^T`` where the Gram matrix D
   of its columns simplifies to a diagonal one, as for a U-joint and a prismatic joint along the leg);
3. per leg, its share ``tau_y = M_yy ydd + h_y + G_y`` of the extended-space dynamics, by default in Kane's
   form body by body in the body frames (``legs="kane"``; ``"lagrange"`` takes the derived M, h, G), and the
   force at its tip, ``phi = J_y^-T tau_y``; the inputs act through ``w = J_y^-T B_y``;
4. the balance of the platform: ``A u = W``, ``A = sum [w; r x w]``,
   ``W = [F; N] + sum [phi; r x phi]`` (6 x 6, solved at run time like ``H u = r``).

Eliminating the multipliers this way is the task-space reduction ``S^T B u = S^T tau`` of thesis Eq. 5.6
multiplied on the left by ``T^-T``: same u, and ``Q_x = T^T W``. Nothing is typed in by hand: the twist
map, the tip points, the leg Jacobians and the dynamics all come from the description and its derivation.
"""

from __future__ import annotations

from ..lazy import sympy as sp

from ..description.mechanism import Mechanism
from ..description.rotations import skew, vee
from .inverse import jets
from .lagrange import Dynamics, simplify_entry



def _split(eta, x, y):
    """``eta = f(y) - e(x)`` for an expression additive in its x and y parts: returns (f, e); constants go to f."""
    fy, ex = sp.Integer(0), sp.Integer(0)
    xs, ys = set(x), set(y)
    for term in sp.Add.make_args(eta):
        fs = term.free_symbols
        if fs & xs and fs & ys:
            raise ValueError(f"the constraint {eta} couples the pose and the leg coordinates in one term")
        if fs & xs:
            ex -= term
        else:
            fy += term
    return fy, ex


def _defs(prologue, name, values):
    """Append ``name_k = values[k]`` to the prologue; returns the symbols (constants and zeros are kept inline)."""
    out = []
    for k, v in enumerate(values):
        v = sp.sympify(v)
        if v.is_number or v.is_Symbol or (v.is_Mul and len(v.args) == 2 and v.args[0] == -1 and v.args[1].is_Symbol):
            out.append(v)      # a negated symbol is folded into its uses (a - b, not a + (-b))
            continue
        s = sp.Symbol(f"{name}{k}", real=True)
        prologue.append((s, v))
        out.append(s)
    return sp.Matrix(out)


def _kane(mech, dyn, cols, qd, qdd, trig, pro, name):
    """The generalised inertia and gravity forces ``M_yy ydd + h_y + G_y`` of the bodies moved by the
    coordinates ``cols`` alone, in Kane's form with every vector in the body frame: ``sum Jv_b^T m (a_b - g_b)
    + Jw^T (I alpha + w x I w)``, ``Jv_b = R^T Jv``; bodies that turn together (same rotation) share one
    angular velocity, acceleration and moment, with the sum of their inertias."""
    q = list(dyn.q)
    y = [q[k] for k in cols]
    yd, ydd = sp.Matrix([qd[k] for k in cols]), sp.Matrix([qdd[k] for k in cols])
    g = sp.Matrix(mech.gravity)
    tau = sp.zeros(len(cols), 1)
    groups = {}
    for body in mech.bodies:
        moved = (body.position.free_symbols | body.rotation.free_symbols) & set(q)
        if not moved or not moved <= set(y):
            continue
        groups.setdefault(sp.ImmutableMatrix(body.rotation), []).append(body)
    for n_rot, (R, bodies) in enumerate(groups.items()):
        R = sp.Matrix(R)
        Jw = dyn.Jw[bodies[0].name].extract(list(range(3)), cols)
        wb = _defs(pro, f"{name}w{n_rot}_", list((Jw * yd).xreplace(trig)))
        alb = _defs(pro, f"{name}al{n_rot}_",
                    list((Jw * ydd + (Jw * yd).jacobian(y) * yd).applyfunc(simplify_entry).xreplace(trig)))
        I = sp.zeros(3, 3)
        for body in bodies:
            I += sp.Matrix(body.inertia)
        Nb = _defs(pro, f"{name}N{n_rot}_", list(I * alb + wb.cross(I * wb)))
        tau += Jw.xreplace(trig).T * Nb
        gb = _defs(pro, f"{name}g{n_rot}_", list((R.T * g).applyfunc(simplify_entry).xreplace(trig)))
        for body in bodies:
            Jv = dyn.Jv[body.name].extract(list(range(3)), cols)
            Jvb = (R.T * Jv).applyfunc(simplify_entry)
            bias = (R.T * ((Jv * yd).jacobian(y) * yd)).applyfunc(simplify_entry)
            Jvb_s = Jvb.xreplace(trig)
            ab = _defs(pro, f"{name}a{body.name}_", list(Jvb_s * ydd + bias.xreplace(trig)))
            Fb = _defs(pro, f"{name}F{body.name}_", list(body.mass * (ab - gb)))
            tau += Jvb_s.T * Fb
    return tau


def twist_inverse_system(mech: Mechanism, dyn: Dynamics, closed_form: dict, indep, blocks, input_matrix,
                         accel_symbols, platform: str = "platform", legs="kane"):
    """The inverse dynamics ``A u = W`` in the platform's twist coordinates (see the module docstring).

    Parameters
    ----------
    mech, dyn : the mechanism and its derivation (``dyn.M``, ``dyn.h``, ``dyn.G`` in q, qd)
    closed_form : {dependent coordinate: expression in the pose and the parameters} (the closed-form IK)
    indep : indices of the pose coordinates x in q
    blocks : list of (constraint rows, q indices) of the legs (the square blocks of J_y)
    input_matrix : constant Matrix B (n x n_u), Q = B u; the pose rows must be zero
    accel_symbols : the symbols of qdd, one per coordinate
    platform : the name of the body moved by x alone
    legs : "kane" (the legs' dynamics body by body, in body frames) or "lagrange" (``dyn.M``, ``dyn.h``, ``dyn.G``)

    Returns ``(prologue, A, W, dets, QT, leg_vectors)``: ordered definitions, in x, xd, xdd and the parameters (the leg
    rates and accelerations among them, as the symbols ``qd[k]``, ``accel_symbols[k]``); the 6 x n_u matrix A
    and the wrench W; the leg Jacobian determinants (zero where a leg is singular); and ``T^T`` (n_x x 6),
    with which ``Q_x = T^T W`` is the task-space generalised force of :func:`~pmdyn.symbolic.inverse.
    inverse_dynamics_system`; ``leg_vectors`` maps the leg vectors (as expressions in the pose) to their
    symbols, so that other expressions of the pose (e.g. the IK's guards) can share them (``xreplace``).
    """
    q, qd = list(dyn.q), list(dyn.qd)
    ix = list(indep)
    x, xd, xdd = [q[i] for i in ix], [qd[i] for i in ix], [accel_symbols[i] for i in ix]
    B = sp.Matrix(input_matrix)
    if any(B[i, j] != 0 for i in ix for j in range(B.shape[1])):
        raise ValueError("the twist organisation needs inputs that act on the leg coordinates only")
    body = next(b for b in mech.bodies if b.name == platform)
    if (body.position.free_symbols | body.rotation.free_symbols) & (set(q) - set(x)):
        raise ValueError(f"body {platform!r} must move with the pose coordinates alone")
    pro = []
    # 1. the platform: rotation, twist, its rate, and its Newton-Euler wrench about the centre of mass
    R_expr = sp.Matrix(body.rotation)
    R = _defs(pro, "_R", list(R_expr)).reshape(3, 3)
    p = sp.Matrix(body.position)
    Jv = p.jacobian(x)
    Jw = sp.Matrix.hstack(*[vee(R_expr.diff(xk) * R_expr.T).applyfunc(simplify_entry) for xk in x])
    xdv, xddv = sp.Matrix(xd), sp.Matrix(xdd)
    v = _defs(pro, "_v", list(Jv * xdv))
    # the twist map's entries (world and body frame) and their time derivatives along their expression graph
    Jwb = sp.Matrix.hstack(*[vee(R_expr.T * R_expr.diff(xk)).applyfunc(simplify_entry) for xk in x])
    jdefs, jval, jdot, _ = jets(list(Jw) + list(Jwb), x, xd, xdd, prefix="_jw")
    pro += jdefs
    nw = len(Jw)
    Jw_s, Jw_d = sp.Matrix(jval[:nw]).reshape(*Jw.shape), sp.Matrix(jdot[:nw]).reshape(*Jw.shape)
    Jwb_s, Jwb_d = sp.Matrix(jval[nw:]).reshape(*Jw.shape), sp.Matrix(jdot[nw:]).reshape(*Jw.shape)
    w = _defs(pro, "_w", list(Jw_s * xdv))
    a = _defs(pro, "_a", list(Jv * xddv + (Jv * xdv).jacobian(x) * xdv))
    al = _defs(pro, "_al", list(Jw_s * xddv + Jw_d * xdv))
    g = sp.Matrix(mech.gravity)
    I = sp.Matrix(body.inertia)
    wb = _defs(pro, "_wb", list(Jwb_s * xdv))
    alb = _defs(pro, "_alb", list(Jwb_s * xddv + Jwb_d * xdv))
    Nb = _defs(pro, "_Nb", list(I * alb + wb.cross(I * wb)))
    W = sp.Matrix.vstack(body.mass * (a - g), R * Nb)
    # the acceleration of a platform point r from the centre of mass is a + K r, K = [alpha]x + [omega]x^2
    K = _defs(pro, "_K", list(skew(al) + w * w.T - (w.T * w)[0] * sp.eye(3))).reshape(3, 3)
    A = sp.zeros(6, B.shape[1])
    dets, leg_vectors = [], {}
    for leg, (rows, cols) in enumerate(blocks):
        rows, cols = list(rows), list(cols)
        y = [q[k] for k in cols]
        # 2. the leg's tip: a point of the platform, e = p + R s
        f, e = zip(*[_split(dyn.eta[r], x, y) for r in rows])
        f, e = sp.Matrix(f), sp.Matrix(e)
        s = (R_expr.T * (e - p)).applyfunc(simplify_entry)
        if s.free_symbols & set(x):
            raise ValueError(f"leg {leg + 1}: its tip is not a point fixed in body {platform!r}")
        r = _defs(pro, f"_r{leg}_", list(R * s))
        # the leg vector d = e - (f's constant part) replaces the pose in the closed form
        const = f.applyfunc(lambda t: sp.Add(*[a for a in sp.Add.make_args(t) if not a.free_symbols & set(y)]))
        d_expr = e - const
        d = _defs(pro, f"_d{leg}_", list(r + p - const))
        cf = {}
        leg_vectors.update({**dict(zip(d_expr, d)), **{-de: -dk for de, dk in zip(d_expr, d)}})
        for k in cols:
            val = closed_form[q[k]].xreplace(leg_vectors)
            if val.free_symbols & set(x):
                raise ValueError(f"leg {leg + 1}: the closed form of {q[k]} is not a function of the leg vector")
            cf[q[k]] = val
        ed = _defs(pro, f"_ed{leg}_", list(v + w.cross(r)))
        edd = _defs(pro, f"_edd{leg}_", list(a + K * r))
        # sines, cosines and values of the leg coordinates as intermediates (sin(atan2(a, b)) = a / sqrt(a^2 + b^2))
        trig = {}
        for k in cols:
            c = q[k]
            for fn, tag in ((sp.sin, "s"), (sp.cos, "c")):
                trig[fn(c)] = _defs(pro, f"_{tag}{c.name}", [fn(cf[c])])[0]
        for k in cols:
            trig[q[k]] = _defs(pro, f"_{q[k].name}", [cf[q[k]]])[0]
        # the leg's rates: yd = J_y^-1 ed, ydd = J_y^-1 (edd - Jd_y yd), J_y = df/dy
        Jy = f.jacobian(y)
        yd = sp.Matrix([qd[k] for k in cols])
        bias = (Jy * yd).jacobian(y) * yd
        gram = (Jy.T * Jy).applyfunc(simplify_entry)
        if gram.is_diagonal():
            # orthogonal columns (e.g. a U-joint and a prismatic joint along the leg): J_y^-1 = D^-1 J_y^T, and
            # the bias J_y^-1 Jd_y yd simplified as one expression
            Jinv = (sp.diag(*[1 / gram[k, k] for k in range(len(cols))]) * Jy.T).applyfunc(simplify_entry)
            adj = _defs(pro, f"_Ji{leg}_", list(Jinv.xreplace(trig))).reshape(*Jy.shape)
            det = sp.Mul(*[gram[k, k] for k in range(len(cols))]).xreplace(trig)     # det(J_y)^2
            inv_det = sp.Integer(1)
        else:
            Jy_s = _defs(pro, f"_J{leg}_", list(Jy.xreplace(trig))).reshape(*Jy.shape)
            adj = _defs(pro, f"_adj{leg}_", list(Jy_s.adjugate())).reshape(3, 3)
            det = Jy_s.det(method="berkowitz")
            inv_det = _defs(pro, f"_id{leg}", [1 / det])[0]
        dets.append(det)
        for k, val in zip(cols, adj * ed * inv_det):
            pro.append((qd[k], val))
        if gram.is_diagonal():
            yb = _defs(pro, f"_jb{leg}_", list((Jinv * bias).applyfunc(simplify_entry).xreplace(trig)))
        else:
            yb = adj * _defs(pro, f"_jb{leg}_", list(bias.xreplace(trig))) * inv_det
        for k, val in zip(cols, adj * edd * inv_det - yb):
            pro.append((accel_symbols[k], val))
        # 3. the leg's dynamics and the force at its tip
        if legs == "kane":
            tau = _kane(mech, dyn, cols, qd, accel_symbols, trig, pro, f"_k{leg}_")
        else:
            qddv = sp.Matrix(accel_symbols)
            tau = (dyn.M.extract(cols, list(range(len(q)))) * qddv + dyn.h.extract(cols, [0])
                   + dyn.G.extract(cols, [0])).xreplace(trig)
        tau = _defs(pro, f"_tau{leg}_", list(tau))
        phi = _defs(pro, f"_phi{leg}_", list(adj.T * tau * inv_det))
        wu = (adj.T * B.extract(cols, list(range(B.shape[1]))) * inv_det)
        # 4. the platform's balance
        A += sp.Matrix.vstack(wu, sp.Matrix.hstack(*[r.cross(wu[:, j]) for j in range(wu.shape[1])]))
        W += sp.Matrix.vstack(phi, r.cross(phi))
    T = sp.Matrix.vstack(Jv, Jw)
    return pro, A, W, sp.Matrix(dets), T.T, leg_vectors


__all__ = ["twist_inverse_system"]
