"""The SRSPM's inverse dynamics organised around the platform's twist and wrench (:mod:`pmdyn.symbolic.newton_euler`),
its operation count, and a numeric evaluation of the generated code for the tests.

The count is made exactly as the count of :meth:`ExtendedTask.inverse_dynamics`' generated system (Chapter 1,
Appendix B): the operations of the generated code after one joint common-subexpression elimination
(:func:`pmdyn.codegen.kernel.lower`, sympy's ``count_ops``), with the IK's validity guards and the leg Jacobians'
singularity values among the outputs, plus the multiplications and additions of the 6 x 6 solve
(:func:`pmdyn.codegen.reduced.solve_flops`).

A Chapter 1 cell (Table 1.1's row; ``THESIS_TOTALS`` and ``glue`` as in that chapter)::

    from pmdyn.mechanisms.srspm.inverse_ne import inverse_ops
    ne = inverse_ops()     # generated once into the kernel cache (about a minute), then read from it
    row = ne["table_row"]  # kin_mul, kin_add, dyn_mul, dyn_add (+ fn, 0): the columns of Table 1.1
    assert row["kin_mul"] + row["kin_add"] + row["dyn_mul"] + row["dyn_add"] + row["fn"] == ne["total"]
    for part, n in ne["parts"].items():          # where the operations go
        print(f"{part:<55} {n:5d}")

The split by kind of a single part can move a few operations between kinds (each cumulative lowering is its
own CSE); the totals, ``table_row`` and ``mul``/``add`` of the whole are exact.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from ...lazy import sympy as sp

from ...codegen import cache, keys
from ...codegen.kernel import LOWERING, Block, lower
from ...codegen.reduced import ops_by_type, solve_flops
from .description import inverse_kinematics, stroke_symbols
from ...symbolic.newton_euler import twist_inverse_system
from .specification import ExtendedTask

MUL_KINDS = ("MUL", "DIV", "POW")
#: the parameters a hand-derived count would take as zero: every product of inertia, the z offsets of the joints
SIMPLIFIED = tuple(f"I_{b}_{k}" for b in ("p", "rod", "cyl") for k in ("xy", "xz", "yz")) + tuple(
    f"{ab}{i}_z" for ab in "ab" for i in range(1, 7))
ADD_KINDS = ("ADD", "SUB", "NEG")


def twist_system(task: ExtendedTask | None = None, legs="kane"):
    """The SRSPM's symbolic inverse dynamics ``A f = W`` in twist coordinates, from the description of
    :func:`pmdyn.mechanisms.srspm.description.extended_mechanism` and its derivation (the model of ``task``).

    Returns a dict: ``prologue``, ``A``, ``W``, ``dets``, ``QT`` (:func:`~pmdyn.symbolic.newton_euler.
    twist_inverse_system`), ``guards`` (the IK's guards, in the leg vectors), ``inputs`` (the argument groups
    x, xd, xdd, p, lim of the generated function)."""
    task = ExtendedTask(compiled=False) if task is None else task
    model, projection = task.model, task.projection
    mech = model.mechanism
    B = sp.Matrix(mech.forces).jacobian(sp.Matrix(mech.inputs))
    values, guards = inverse_kinematics()
    qdd = [sp.Symbol(f"{c.name}_dd", real=True) for c in mech.coordinates]
    solver = projection.solver
    block_cols = projection.dep[solver.block_cols]
    blocks = [(list(map(int, r)), list(map(int, c))) for r, c in zip(solver.block_rows, block_cols)]
    indep = list(map(int, projection.indep))
    pro, A, W, dets, QT, legv = twist_inverse_system(mech, model.dynamics, values, indep, blocks, B, qdd, legs=legs)
    speeds = mech.speeds()
    inputs = [("x", [mech.coordinates[i] for i in indep]), ("xd", [speeds[i] for i in indep]),
              ("xdd", [qdd[i] for i in indep]), ("p", mech.parameters), ("lim", stroke_symbols())]
    return dict(prologue=pro, A=A, W=W, dets=dets, QT=QT, inputs=inputs,
                guards=sp.Matrix([e.xreplace(legv) for _, _, e in guards]))


def _lower(system, outputs, name="srspm-inverse-twist"):
    return lower(name, system["inputs"], outputs, "pmdyn_srspm_inverse_twist", prologue=system["prologue"])


def _outputs(system, qx=False):
    out = [("A", system["A"], False), ("W", system["W"], False), ("det", system["dets"], False),
           ("guard", system["guards"], False)]
    if qx:
        out.append(("Qx", system["QT"] * system["W"], False))
    return out


def _count(system, low):
    """The operation count of a lowering of the system, with the 6 x 6 solve and the breakdown by step."""
    solve = solve_flops(6)
    ops = ops_by_type(low)
    mul = sum(ops.get(k, 0) for k in MUL_KINDS) + solve["mul"]
    add = sum(ops.get(k, 0) for k in ADD_KINDS) + solve["add"]
    fn = sum(v for k, v in ops.items() if k not in MUL_KINDS + ADD_KINDS)
    total = low["cse_ops"] + solve["mul"] + solve["add"]
    assert total == mul + add + fn
    out = dict(total=total, generated=low["cse_ops"], solve=solve["mul"] + solve["add"], mul=mul, add=add, fn=fn,
               by_type=ops)
    names = [s for s, _ in system["prologue"]]
    speeds = {s for _, syms in system["inputs"][1:3] for s in syms}
    groups = [("platform twist and its rate", r"_(R|v|w|a|al|wb|alb|K)\d+|_jw.*"),
              ("leg tips: position, velocity, acceleration", r"_(r|d|wr|ed|edd)\d+_\d+"),
              ("leg rates and accelerations", r"_(s|c).*|_(l|Ji|jb|g)\d*_\d+|.+_dd?"),
              ("leg dynamics (Kane, body frames)", r"_(k|tau)\d+_.*")]
    def kinds(low_):
        o = ops_by_type(low_)
        return dict(mul=sum(o.get(k, 0) for k in MUL_KINDS), add=sum(o.get(k, 0) for k in ADD_KINDS),
                    fn=sum(v for k, v in o.items() if k not in MUL_KINDS + ADD_KINDS), total=low_["cse_ops"])

    chosen, parts, split, prev = [], {}, {}, dict(mul=0, add=0, fn=0, total=0)

    def step(label, now):
        split[label] = {k: now[k] - prev[k] for k in now}
        parts[label] = split[label]["total"]
        return now

    for label, pattern in groups:
        for s in names:
            if s not in chosen and s not in speeds and re.fullmatch(pattern, s.name):
                chosen.append(s)
        prev = step(label, kinds(_lower(system, [("y", sp.Matrix(chosen), False)])))
    prev = step("platform wrench, tip forces and the balance A f = W", kinds(_lower(system, _outputs(system)[:3])))
    step("IK guards", kinds(low))
    parts["6 x 6 solve"] = out["solve"]
    split["6 x 6 solve"] = dict(mul=solve["mul"], add=solve["add"], fn=0, total=out["solve"])
    assert sum(parts.values()) == total
    out["parts"] = parts
    out["parts_by_kind"] = split
    # Table 1.1's split: the kinematics (pose -> twist, leg tips, leg rates; with the IK's guards) and the dynamics
    kin = [label for label, _ in groups[:3]] + ["IK guards"]
    dyn = [label for label in split if label not in kin]
    out["table_row"] = dict(kin_mul=sum(split[k]["mul"] for k in kin), kin_add=sum(split[k]["add"] for k in kin),
                            dyn_mul=sum(split[k]["mul"] for k in dyn), dyn_add=sum(split[k]["add"] for k in dyn),
                            fn=sum(split[k]["fn"] for k in split))
    return out


def _zeroed(system, zero):
    """The system with the parameters named in ``zero`` set to 0 (what-if counts only: the generated code keeps
    every parameter a symbol)."""
    if not zero:
        return system
    rep = {p: sp.Integer(0) for p in system["inputs"][3][1] if p.name in set(zero)}
    out = dict(system)
    out["prologue"] = [(s, sp.sympify(e).xreplace(rep)) for s, e in system["prologue"]]
    for k in ("A", "W", "dets", "QT", "guards"):
        out[k] = system[k].xreplace(rep)
    return out


def _generated(task: ExtendedTask, legs="kane", zero=()):
    """(meta, Python source) of the generated twist-organised inverse dynamics, from the on-disk cache
    (:mod:`pmdyn.codegen.cache`; generated on first use: the derivation, two lowerings and the count's breakdown)."""
    zero = tuple(sorted(zero))
    key = keys.key("twist-inverse", [task.model.key, keys.ik_fingerprint(inverse_kinematics), legs, list(zero),
                                     list(stroke_symbols())],
                   generators=(__name__, "pmdyn.symbolic.newton_euler", *LOWERING,
                               "pmdyn.codegen.reduced"))

    def build(tmp: Path):
        system = _zeroed(twist_system(task, legs=legs), zero)
        low = _lower(system, _outputs(system, qx=True))
        (tmp / "inverse.py").write_text(low["py_src"])
        count = _count(system, _lower(system, _outputs(system)))
        return dict(name="srspm-inverse-twist", generator=__name__, legs=legs, zero=list(zero), ops=count,
                    blocks=[b.to_json() for b in low["blocks"]])

    def loader(entry, meta):
        return meta, (Path(entry) / "inverse.py").read_text()

    return cache.load(key, build, loader, "the twist-organised inverse dynamics")


def inverse_ops(task: ExtendedTask | None = None, legs="kane", zero=()):
    """The operation count of the twist-organised inverse dynamics of the SRSPM, counted like today's.

    Returns a dict: ``total`` (generated operations after CSE + the 6 x 6 solve), ``generated``, ``solve``,
    ``mul`` (multiplications, divisions, powers, with the solve's), ``add`` (additions, subtractions, negations,
    with the solve's), ``fn`` (other function calls), ``by_type`` (the generated code's counts by kind) and
    ``parts``: what each step adds (platform twist and its rate; the legs' tip kinematics; their rates; their
    dynamics; the platform wrench, tip forces and balance; the IK guards; the solve), summing to ``total``;
    ``parts_by_kind``: the same by kind (mul, add, fn, total); and ``table_row``: Table 1.1's columns, ``kin_mul``,
    ``kin_add`` (the first three parts and the guards) and ``dyn_mul``, ``dyn_add`` (the rest), with ``fn`` the
    function calls outside them (0 here: the square roots of the IK count as powers, as in today's count).
    Read from the on-disk cache after the first call (which generates, about a minute).

    ``zero``: names of parameters set to zero, for a what-if count of what the generality of the description
    costs (e.g. :data:`SIMPLIFIED`: the products of inertia and the joints' z offsets, which hand-derived counts
    such as Khalil and Guegan's take as zero); the generated code never does this.
    """
    meta, _ = _generated(ExtendedTask(compiled=False) if task is None else task, legs, zero)
    return meta["ops"]


class TwistInverse:
    """The generated twist-organised inverse dynamics evaluated numerically (its Python source, then a dense
    6 x 6 solve): ``(f, Q_x)`` at (x, xdot, xddot), to compare with :meth:`ExtendedTask.inverse_dynamics`."""

    def __init__(self, task: ExtendedTask | None = None, legs="kane"):
        self.task = ExtendedTask(compiled=False) if task is None else task
        meta, src = _generated(self.task, legs)
        self.meta = meta
        scope = {}
        exec(compile(src, "<srspm-inverse-twist>", "exec"), scope)     # noqa: S102 - our generated code
        self._f = scope["pmdyn_srspm_inverse_twist"]
        self._blocks = {d["name"]: Block.from_json(d) for d in meta["blocks"]}
        self._n = sum(b.size for b in self._blocks.values())
        stroke = self.task.params.stroke if self.task.params.stroke is not None else (-np.inf, np.inf)
        self._lim = list(stroke)

    def __call__(self, x, xdot, xddot):
        flat = np.array(self._f(list(x), list(xdot), list(xddot), list(self.task.p), self._lim, [0.0] * self._n))
        b = self._blocks
        if not np.all(b["guard"].dense(flat) > 0):
            raise ValueError("the pose is outside the IK's domain")
        A, W = b["A"].dense(flat), b["W"].dense(flat)[:, 0]
        f = np.linalg.solve(A, W)
        return f, b["Qx"].dense(flat)[:, 0]


__all__ = ["inverse_ops", "twist_system", "TwistInverse", "SIMPLIFIED"]
