"""The graph-walking measures give exactly sympy's tree results (count_ops, xreplace, free_symbols)."""

import pytest
import sympy as sp

from pmdyn.symbolic.graph import free_symbols_all, free_symbols_each, replace_all, tree_ops

x, y, z = sp.symbols("x y z", real=True)
EDGE_CASES = [
    -x, -x - y, -(x + y) * z, -x / 3, x / (y + 1), -2 / x, 2 * sp.exp(x), sp.exp(x + 1), sp.sqrt(x),
    1 / sp.sqrt(x + y), -sp.Rational(1, 3), x - y + z, -x + y, sp.atan2(x, -y), (x - y) ** -2, sp.Integer(1),
    sp.Integer(0), sp.E, -sp.sin(x) ** 2 / (3 * (y - 1)), x * y * z - 4 * x ** 3 / (y + z) ** 2,
]


@pytest.mark.parametrize("e", EDGE_CASES, ids=str)
def test_tree_ops_is_count_ops(e):
    assert tree_ops([e]) == sp.count_ops(e)


def _shared_tower(depth):
    # each level uses the one below twice: a tree of 2^depth paths on depth distinct nodes
    e = sp.sin(x) - y / (z + 1)
    for k in range(depth):
        e = e * (e + k + 1) - e / (k + 2)
    return e


def test_on_shared_sub_trees():
    e = _shared_tower(6)
    assert tree_ops([e, e + x]) == sp.count_ops(e) + sp.count_ops(e + x)
    rule = {x: z ** 2, y: sp.cos(z)}
    assert replace_all([e, x + y], rule) == [e.xreplace(rule), (x + y).xreplace(rule)]
    assert free_symbols_all([e]) == e.free_symbols
    assert free_symbols_each([e, sp.Integer(3), x]) == [e.free_symbols, set(), {x}]


def test_on_a_derivation():
    from pmdyn.mechanisms.three_rpr.description import mechanism
    from pmdyn.symbolic import derive
    d = derive(mechanism())
    exprs = [e for mat in (d.M, d.h, d.G, d.J, d.gamma) for e in mat]
    assert tree_ops(exprs) == sum(sp.count_ops(e) for e in exprs)
    syms = sorted(free_symbols_all(exprs), key=str)
    assert set(syms) == set().union(*(e.free_symbols for e in exprs))
    rule = {s: sp.Symbol(f"r_{k}", real=True) for k, s in enumerate(syms)}
    assert replace_all(exprs, rule) == [e.xreplace(rule) for e in exprs]


def test_a_wrong_count_is_seen():
    # the count is of the tree, not of the distinct nodes: a shared sub-tree counts once per use
    e = _shared_tower(3)
    distinct = len({n for n in sp.preorder_traversal(e)})
    assert tree_ops([e]) == sp.count_ops(e) > distinct
