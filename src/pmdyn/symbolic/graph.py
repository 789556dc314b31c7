"""Tree measures and substitutions of sympy expressions computed on their graph, each distinct node once.

A derivation that composes maps (a pose through tips through coordinates) gives expressions whose trees share
sub-trees many times over: counted or substituted as trees (sympy's ``count_ops``, ``xreplace``,
``free_symbols`` all walk every path), they cost time that grows with the tree, not with the number of
distinct nodes. These functions give the same results (the tree operation count, the same substituted
expressions, the same symbols) and visit each distinct node once.
"""

from __future__ import annotations

from ..lazy import sympy as sp

__all__ = ["tree_ops", "fold", "replace_all", "free_symbols_all", "free_symbols_each"]


def _local_ops(a):
    """sympy's ``count_ops`` step on one node: (operations counted at it, the nodes it goes on to)."""
    from sympy.core.function import _coeff_isneg
    from sympy.simplify.radsimp import fraction
    S = sp.S
    ops = 0
    if a.is_Rational:
        if a is not S.One:
            return int(a.p < 0) + int(a.q != 1), ()
    elif a.is_Mul:
        if _coeff_isneg(a):
            ops += 1
            a = a.as_two_terms()[1] if a.args[0] is S.NegativeOne else -a
        n, d = fraction(a)
        if n.is_Integer:
            return ops + 1 + bool(n < 0), (d,)
        if d is not S.One:
            return ops + 1, ((d, n) if not d.is_Integer else (n,))
    elif a.is_Add:
        negs, nxt = 0, []
        for i, ai in enumerate(a.args):
            if _coeff_isneg(ai):
                negs += 1
                nxt.append(-ai)
            else:
                nxt.append(ai)
            ops += int(i > 0)
        if negs == len(a.args):
            ops += 1
        return ops, tuple(nxt)
    # what count_ops does with the node (a negated product possibly no longer a product) past the cases above
    if a.is_Pow and a.exp is S.NegativeOne:
        return ops + 1, (a.base,)
    if a == S.Exp1:
        return ops + 1, ()
    if a.is_Pow and a.base == S.Exp1:
        return ops + 1, (a.exp,)
    if a.is_Mul:
        ops += len(a.args) - 1
    elif a.args and (a.is_Pow or a.is_Function or isinstance(a, sp.Derivative)):
        ops += 1
    return ops, (() if a.is_Symbol else a.args)


def tree_ops(exprs) -> int:
    """The total of ``sympy.count_ops(e)`` over ``exprs`` (the operations of the trees), from each distinct
    node's count once.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> s = sp.sin(x - y) ** 2 / (x + 1)
    >>> e = s * (s + y) - s / 3
    >>> tree_ops([e, x * y]) == sp.count_ops(e) + sp.count_ops(x * y)
    True
    """
    memo = {}
    total = 0
    for e in exprs:
        e = sp.sympify(e)
        if not isinstance(e, sp.Expr) or e.is_Relational:
            total += int(sp.count_ops(e))
            continue
        stack = [e]
        while stack:
            node = stack[-1]
            if node in memo:
                stack.pop()
                continue
            local, nxt = _local_ops(node)
            pending = [c for c in nxt if c not in memo]
            if pending:
                stack.extend(pending)
                continue
            memo[node] = local + sum(memo[c] for c in nxt)
            stack.pop()
        total += memo[e]
    return int(total)


def fold(exprs, leaf, combine, memo=None) -> list:
    """The value of every expression in ``exprs`` by one post-order walk of their graph, each distinct node once:
    ``leaf(node)`` gives a node's value outright (or None: its arguments are walked), ``combine(node, values)``
    a node's value from its arguments' values. ``memo`` (node -> value) may hold known values.

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> fold([x + 1, (x + 1) ** 2], lambda n: 1 if not n.args else None, lambda n, v: 1 + sum(v))
    [3, 5]
    """
    memo = {} if memo is None else memo
    out = []
    for e in exprs:
        e = sp.sympify(e)
        stack = [e]
        while stack:
            node = stack[-1]
            if node in memo:
                stack.pop()
                continue
            value = leaf(node)
            if value is None:
                pending = [a for a in node.args if a not in memo]
                if pending:
                    stack.extend(pending)
                    continue
                value = combine(node, [memo[a] for a in node.args])
            memo[node] = value
            stack.pop()
        out.append(memo[e])
    return out


def replace_all(exprs, rule):
    """``[e.xreplace(rule) for e in exprs]``, each distinct node rebuilt once.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> replace_all([sp.sin(x) * x, x + 1], {x: y})
    [y*sin(y), y + 1]
    """
    def rebuilt(node, new):
        # as xreplace: a node is rebuilt only when one of its arguments changed
        return node.func(*new) if any(n is not a for n, a in zip(new, node.args)) else node

    return fold(exprs, lambda node: rule.get(node), rebuilt)


def free_symbols_all(exprs) -> set:
    """The union of the free symbols of ``exprs`` (symbols only: no bound variables in these expressions).

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> sorted(free_symbols_all([sp.sin(x) + 1, y]), key=str)
    [x, y]
    """
    seen, found = set(), set()
    stack = [sp.sympify(e) for e in exprs]
    while stack:
        node = stack.pop()
        if node in seen:
            continue
        seen.add(node)
        if node.is_Symbol:
            found.add(node)
        elif isinstance(node, (sp.Derivative, sp.Subs, sp.Lambda)) or getattr(node, "bound_symbols", ()):
            found |= node.free_symbols
        else:
            stack.extend(node.args)
    return found


def free_symbols_each(exprs) -> list:
    """``[e.free_symbols for e in exprs]`` (as frozensets), each distinct node's symbols found once.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> [sorted(s, key=str) for s in free_symbols_each([sp.sin(x) + y, sp.Integer(2)])]
    [[x, y], []]
    """
    def leaf(node):
        if node.is_Symbol:
            return frozenset((node,))
        if not node.args or isinstance(node, (sp.Derivative, sp.Subs, sp.Lambda)):
            return frozenset(node.free_symbols)
        return None

    return fold(exprs, leaf, lambda node, found: frozenset().union(*found))
