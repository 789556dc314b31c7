"""derive() takes the bodies in groups that share coordinates and derives each distinct group once: a group that
is another one renamed (a leg of a parallel manipulator) reuses the first one's result. These tests check that
the reused result is exactly (structurally) what deriving that group directly gives, and that groups that only
look alike are not confused."""

import pytest
import sympy as sp

from pmdyn.description import Body, Mechanism, rot_x, rot_y
from pmdyn.symbolic import lagrange
from pmdyn.symbolic.lagrange import body_groups, canonical_group, derive


def _leg(i, mass, length):
    """A two-angle leg (a U-joint pendulum) at its own base point, with its own coordinates."""
    phi, psi = sp.symbols(f"phi{i} psi{i}", real=True)
    b = sp.Matrix(sp.symbols(f"b{i}_x b{i}_y b{i}_z", real=True))
    R = rot_y(phi) * rot_x(psi)
    I = sp.diag(*sp.symbols("I_xx I_yy I_zz", real=True))
    return (phi, psi), Body(f"leg{i}", mass, I, b + length * R * sp.Matrix([0, 0, 1]), R)


def _mechanism(legs, name="toy"):
    g = sp.Symbol("g", real=True)
    coords = tuple(c for cs, _ in legs for c in cs)
    return Mechanism(name, coords, [body for _, body in legs], gravity=(0, 0, -g))


def _count_groups_derived(monkeypatch):
    calls = []
    original = lagrange._derive_group

    def counting(bodies, *args):
        calls.append([b.name for b in bodies])
        return original(bodies, *args)

    monkeypatch.setattr(lagrange, "_derive_group", counting)
    return calls


def _block(d, cols):
    return (d.M.extract(cols, cols), d.h.extract(cols, [0]), d.G.extract(cols, [0]))


def test_a_renamed_leg_gives_exactly_its_direct_derivation(monkeypatch):
    m, l = sp.symbols("m l", real=True)
    legs = [_leg(1, m, l), _leg(2, m, l)]
    calls = _count_groups_derived(monkeypatch)
    both = derive(_mechanism(legs))
    assert calls == [["leg1"]]                      # the second leg was not derived again
    alone = derive(_mechanism([legs[1]], "second-alone"))
    assert calls == [["leg1"], ["leg2"]]
    M, h, G = _block(both, [2, 3])
    assert M == alone.M and h == alone.h and G == alone.G        # structurally equal, not only in value
    assert both.Jv["leg2"][:, 2:] == alone.Jv["leg2"] and both.Jw["leg2"][:, 2:] == alone.Jw["leg2"]
    assert both.Jv["leg2"][:, :2] == sp.zeros(3, 2)
    assert sp.expand(both.T - derive(_mechanism([legs[0]])).T - alone.T) == 0
    # the two legs' blocks are the same expressions with the symbols renamed, and they do differ
    assert _block(both, [0, 1])[0] != M


def test_legs_that_only_look_alike_are_derived_each(monkeypatch):
    # the second leg's mass and length play swapped roles in the sorted parameter order: not the same form
    m, l = sp.symbols("m l", real=True)
    a_len, z_mass = sp.symbols("a_len z_mass", real=True)
    legs = [_leg(1, m, l), _leg(2, z_mass, a_len), _leg(3, l, m)]      # the third: mass and length swapped
    calls = _count_groups_derived(monkeypatch)
    both = derive(_mechanism(legs))
    assert calls == [["leg1"], ["leg2"], ["leg3"]]
    for k, leg in enumerate(legs):
        alone = derive(_mechanism([leg]))
        cols = [2 * k, 2 * k + 1]
        assert _block(both, cols) == (alone.M, alone.h, alone.G)


def test_a_wrong_renaming_would_be_seen():
    # what the comparison above guards against: the first leg's result renamed with mass and length swapped
    m, l = sp.symbols("m l", real=True)
    legs = [_leg(1, m, l), _leg(2, m, l)]
    first = derive(_mechanism([legs[0]]))
    direct = derive(_mechanism([legs[1]]))
    phi1, psi1 = legs[0][0]
    phi2, psi2 = legs[1][0]
    ren = {phi1: phi2, psi1: psi2, sp.Symbol("phi1_d", real=True): sp.Symbol("phi2_d", real=True),
           sp.Symbol("psi1_d", real=True): sp.Symbol("psi2_d", real=True)}
    ren.update({sp.Symbol(f"b1_{a}", real=True): sp.Symbol(f"b2_{a}", real=True) for a in "xyz"})
    assert first.M.xreplace(ren) == direct.M
    ren.update({m: l, l: m})
    assert first.M.xreplace(ren) != direct.M


def test_groups_follow_shared_coordinates():
    m, l = sp.symbols("m l", real=True)
    (phi, psi), leg = _leg(1, m, l)
    x = sp.Symbol("x", real=True)
    slider = Body("slider", m, sp.zeros(3), sp.Matrix([x, 0, 0]), sp.eye(3))
    tip = Body("tip", m, sp.zeros(3), sp.Matrix([x + sp.cos(psi), 0, 0]), sp.eye(3))
    groups = body_groups([leg, slider, tip], (x, phi, psi))
    assert [(cols, [b.name for b in bodies]) for cols, bodies in groups] == [((0, 1, 2), ["leg1", "slider", "tip"])]
    groups = body_groups([slider, leg], (x, phi, psi))
    assert [(cols, [b.name for b in bodies]) for cols, bodies in groups] == [((0,), ["slider"]),
                                                                              ((1, 2), ["leg1"])]


def test_placeholders_keep_assumptions():
    m, l = sp.symbols("m l", real=True)
    (phi, psi), leg = _leg(1, m, l)
    form_real, _ = canonical_group([leg], [phi, psi], [])
    th, ps = sp.symbols("phi1 psi1")                               # no assumptions
    R = rot_y(th) * rot_x(ps)
    b = sp.Matrix(sp.symbols("b1_x b1_y b1_z", real=True))
    inertia = sp.diag(*sp.symbols("I_xx I_yy I_zz", real=True))
    plain = Body("leg", m, inertia, b + l * R * sp.Matrix([0, 0, 1]), R)
    form_plain, _ = canonical_group([plain], [th, ps], [])
    assert form_real != form_plain
    same = Body("leg", m, inertia, b + l * rot_y(phi) * rot_x(psi) * sp.Matrix([0, 0, 1]), rot_y(phi) * rot_x(psi))
    assert canonical_group([same], [phi, psi], [])[0] == form_real


@pytest.mark.parametrize("leg", [6])
def test_srspm_leg_reused_equals_its_direct_derivation(leg):
    from pmdyn.mechanisms.srspm.description import extended_mechanism
    mech = extended_mechanism()
    d = derive(mech)
    bodies = [b for b in mech.bodies if b.name in (f"rod{leg}", f"cylinder{leg}")]
    names = [f"phi{leg}", f"psi{leg}", f"l{leg}"]
    cols = [k for k, c in enumerate(mech.coordinates) if c.name in names]
    sub = Mechanism("one-leg", tuple(mech.coordinates[k] for k in cols), bodies, mech.gravity)
    alone = derive(sub)
    assert _block(d, cols) == (alone.M, alone.h, alone.G)


def test_a_renamed_block_inverse_is_its_direct_one():
    from pmdyn.symbolic.inverse import block_inverse_parts
    x, y = sp.symbols("x y", real=True)

    def block(i):
        a, b = sp.symbols(f"a{i} b{i}", real=True)
        return sp.Matrix([[sp.cos(x) * a, b, 1], [y, a * b, sp.sin(y)], [a + x, 0, b ** 2]])

    solved = {}
    first = block_inverse_parts(block(1), solved)
    second = block_inverse_parts(block(12), solved)            # numbered past 9: same natural order
    assert len(solved) == 1
    direct = block_inverse_parts(block(12))
    assert second[0] == direct[0] and second[1] == direct[1]
    assert first[1] != second[1]
    other = block(3).xreplace({x: y, y: x})                    # the shared symbols in other roles: a new form
    assert block_inverse_parts(other, solved)[1] == block_inverse_parts(other)[1]
    assert len(solved) == 2
