"""Inverse dynamics in independent coordinates as one symbolic system, small by construction.

For a mechanism whose dependent coordinates y have a closed form y(x) (e.g. the SRSPM's inverse
kinematics) and whose constraint Jacobian has square blocks J_y,b on them (one per leg), the equations

    tau = M qdd + h + G = J^T lambda + B u,        tau = (tau_x, tau_y)

are solved for the inputs u without forming S or any n x n product: block by block,
lambda_b = J_y,b^-T (tau_y,b - B_y,b u), and the rows of x leave the square system

    H u = r,    H = sum_b J_x,b^T J_y,b^-T B_y,b - B_x,    r = sum_b J_x,b^T J_y,b^-T tau_y,b - tau_x.

(H u = r is S^T B u = S^T tau of thesis Eq. 5.6 with S = [I; -J_y^-1 J_x].) The states of the dependent
coordinates come from :func:`jets`: value, first and second time derivative of y(x) by forward-mode
differentiation along the common-subexpression graph of the closed form, so no Jacobian of y is formed.
"""

from __future__ import annotations

import re

from ..lazy import sympy as sp

from .lagrange import Dynamics



def jets(exprs, variables, rates, accelerations=None, prefix="_jet"):
    """Value, first and second time derivative of each expression f(variables).

    The variables move with the given rates and accelerations (symbols or expressions). Every node
    ``w = g(a, b, ...)`` of the expressions' CSE graph gets ``w' = sum g_a a'`` and
    ``w'' = sum g_a a'' + sum g_ab a' b'``, so shared factors are differentiated once.

    Returns ``(definitions, values, firsts, seconds)``: ordered (symbol, expression) definitions to evaluate
    first, and per expression its value, first and second derivative in terms of those symbols. Without
    ``accelerations`` the jets stop at first order (``seconds`` is None).

    Examples
    --------
    >>> import sympy as sp
    >>> x, xd = sp.symbols("x xd")
    >>> defs, values, firsts, seconds = jets([sp.sin(x) ** 2], [x], [xd])
    >>> firsts[0], seconds
    (2*xd*sin(x)*cos(x), None)
    """
    subs, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols(prefix), order="canonical")
    order = 1 if accelerations is None else 2
    d1 = dict(zip(variables, rates))
    d2 = dict(zip(variables, accelerations)) if order == 2 else {}
    defs = []

    def jet(f):
        # a fixed order: d/db(d/da f) and d/da(d/db f) are equal but may be written differently
        args = sorted((a for a in f.free_symbols if a in d1), key=sp.default_sort_key)
        grads = {a: sp.diff(f, a) for a in args}
        first = sp.Add(*[grads[a] * d1[a] for a in args])
        if order == 1:
            return first, None
        second = sp.Add(*[grads[a] * d2[a] for a in args])
        for i, a in enumerate(args):
            for b in args[i:]:
                hab = sp.diff(grads[a], b)
                if hab != 0:
                    second += (1 if a == b else 2) * hab * d1[a] * d1[b]
        return first, second

    for w, f in subs:
        first, second = jet(f)
        w1 = sp.Symbol(f"{w.name}_1")
        defs += [(w, f), (w1, first)]
        d1[w] = w1
        if order == 2:
            w2 = sp.Symbol(f"{w.name}_2")
            defs.append((w2, second))
            d2[w] = w2
    values, firsts, seconds = [], [], []
    for r in reduced:
        first, second = jet(r)
        values.append(r)
        firsts.append(first)
        seconds.append(second)
    return defs, values, firsts, (seconds if order == 2 else None)


def jets_and_jacobian(exprs, variables, rates, accelerations):
    """:func:`jets` of the expressions and their Jacobian J = d f / d variables by the same graph's first-order
    rules seeded with each unit rate (no expression is expanded).

    Returns ``(definitions, values, firsts, seconds, J)``: the definitions of :func:`jets` followed by those of
    the Jacobian's columns, and J (len(exprs) x len(variables)) in terms of them.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y, xd, yd, xdd, ydd = sp.symbols("x y xd yd xdd ydd")
    >>> defs, values, firsts, seconds, J = jets_and_jacobian([x * y], [x, y], [xd, yd], [xdd, ydd])
    >>> J
    Matrix([[y, x]])
    """
    defs, values, firsts, seconds = jets(exprs, variables, rates, accelerations)
    first_defs = {w for w, _ in defs if w.name.endswith("_1")}
    prologue, columns = list(defs), []
    for j in range(len(variables)):
        seed = {r: sp.Integer(1 if k == j else 0) for k, r in enumerate(rates)}
        for w, f in defs:
            if w in first_defs:
                wj = sp.Symbol(f"{w.name}_J{j}")
                prologue.append((wj, f.xreplace(seed)))
                seed[w] = wj
        columns.append([e.xreplace(seed) for e in firsts])
    return prologue, values, firsts, seconds, sp.Matrix(columns).T


def closed_form_rates(values, x, xd, prefix="_cfr"):
    """Every coordinate's closed form and its rate along the closed form's expression graph (first-order
    :func:`jets`): ``(definitions, {coordinate: value}, {coordinate: rate})`` for ``values`` {coordinate:
    expression in x}, x moving with the rates xd.

    Examples
    --------
    >>> import sympy as sp
    >>> x, xd, y = sp.symbols("x xd y")
    >>> defs, value, rate = closed_form_rates({y: sp.exp(x)}, [x], [xd])
    >>> value[y], rate[y]
    (exp(x), xd*exp(x))
    """
    coords = list(values)
    defs, vals, firsts, _ = jets([values[c] for c in coords], x, xd, prefix=prefix)
    return defs, dict(zip(coords, vals)), dict(zip(coords, firsts))


def _natural(s):
    parts = re.split(r"(\d+)", s.name)
    return [(0, int(x), "") if x.isdigit() else (1, 0, x) for x in parts], sp.default_sort_key(s)


def block_inverse_parts(Jy, solved=None):
    """``(adj(Jy)^T, det(Jy))`` of a square block, the determinant by Berkowitz's method.

    ``solved`` (a dict kept between calls) holds the blocks already done, each under its form with every
    symbol renamed to a placeholder (in natural order of names, numbers compared as numbers, so that
    numbered intermediates keep their order; assumptions kept): a block that is an earlier one with its
    symbols renamed (another leg's) gets that one's result renamed instead of a new adjugate and determinant.

    Examples
    --------
    >>> import sympy as sp
    >>> a, b = sp.symbols("a b")
    >>> solved = {}
    >>> block_inverse_parts(sp.Matrix([[a, 1], [0, a]]), solved)
    (Matrix([
    [ a, 0],
    [-1, a]]), a**2)
    >>> block_inverse_parts(sp.Matrix([[b, 1], [0, b]]), solved)[1], len(solved)
    (b**2, 1)
    """
    Jy = sp.Matrix(Jy)
    syms = sorted(Jy.free_symbols, key=_natural)
    canon = {s: sp.Symbol(f"_y{k}", **s.assumptions0) for k, s in enumerate(syms)}
    form = sp.ImmutableMatrix(Jy).xreplace(canon)
    if solved is not None and form in solved:
        first, adjT, det = solved[form]
        back = {ph: s for s, ph in canon.items()}
        rename = {s: back[ph] for s, ph in first.items()}
        return adjT.xreplace(rename), det.xreplace(rename)
    adjT = Jy.adjugate().T
    det = Jy.det(method="berkowitz")
    if solved is not None:
        solved[form] = (canon, adjT, det)
    return adjT, det


def inverse_dynamics_system(dyn: Dynamics, closed_form: dict, indep, blocks, input_matrix, accel_symbols):
    """The symbolic inverse-dynamics system ``H u = r`` of a mechanism reduced to independent coordinates.

    Parameters
    ----------
    dyn : the derivation (M, h, G, J in the coordinates q, speeds qd)
    closed_form : {dependent coordinate symbol: expression in the independent coordinates and parameters}
    indep : indices of the independent coordinates in q
    blocks : list of (constraint rows, q indices) of the square blocks of J_y
    input_matrix : constant sympy Matrix B (n x n_u) with Q = B u
    accel_symbols : the symbols of qdd, one per coordinate

    Returns ``(prologue, H, r, dets, tau)``: the ordered definitions of the closed form's expression graph and of the
    dependent coordinates' rates and accelerations (in x, xd, xdd), and the outputs in terms of them (the
    dependent coordinates substituted by their closed form); ``dets`` are the determinants of
    the blocks J_y,b (zero where a block is singular); ``tau`` = M qdd + h + G, for size comparisons.
    """
    q, qd = list(dyn.q), list(dyn.qd)
    n = len(q)
    x = [q[i] for i in indep]
    dep = list(closed_form)
    defs, values, firsts, seconds = jets([closed_form[c] for c in dep], x, [qd[i] for i in indep],
                                         [accel_symbols[i] for i in indep])
    index = {c: i for i, c in enumerate(q)}
    prologue = list(defs)
    closed = {}
    for c, v, v1, v2 in zip(dep, values, firsts, seconds):
        k = index[c]
        closed[q[k]] = v            # substituted, so that e.g. sin(atan2(a, b)) = a / sqrt(a^2 + b^2)
        prologue += [(qd[k], v1), (accel_symbols[k], v2)]
    qdd = sp.Matrix(accel_symbols)
    tau = (dyn.M * qdd + dyn.h + dyn.G).xreplace(closed)
    B = sp.Matrix(input_matrix)
    J = dyn.J.xreplace(closed)
    ix = list(indep)
    H = -B.extract(ix, list(range(B.shape[1])))
    r = -tau.extract(ix, [0])
    dets = []
    solved = {}
    for rows, cols in blocks:
        Jy = J.extract(list(rows), list(cols))
        Jx = J.extract(list(rows), ix)
        adjT, det = block_inverse_parts(Jy, solved)
        dets.append(det)
        # J_y^-T v = adj(J_y)^T v / det: one division per block, shared by r and H
        inv_det = 1 / det
        r += Jx.T * (adjT * tau.extract(list(cols), [0])) * inv_det
        H += Jx.T * (adjT * B.extract(list(cols), list(range(B.shape[1])))) * inv_det
    return prologue, H, r, sp.Matrix(dets), tau


__all__ = ["jets", "jets_and_jacobian", "closed_form_rates", "block_inverse_parts", "inverse_dynamics_system"]
