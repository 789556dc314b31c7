"""Content keys (issue 21 point 1) and one error per failure (point 4).

Every cache and memo key comes from :mod:`pmdyn.codegen.keys`: per kernel kind, changing any input expression,
guard, limit or option gives a new key, and the same inputs give the same key in a new process. The issue's
done-when: a registered mechanism (a copy of the 3-RPR) run on the compiled path, then edited in turn (its IK, a
guard, a limit, a projection option) gives the edited numbers on the compiled path, equal to the numpy path, in
one process and across processes sharing a cache. A pose outside the workspace, or a singular leg block, is the
same error with the same words on every path.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from pmdyn.codegen import control, driver, keys, reduced
from pmdyn.codegen.kernel import compiler, kernel_key
from pmdyn.codegen.model import Model
from pmdyn.errors import KinematicsError, SingularityError
from pmdyn.formulations import extended, kernels, registry
from pmdyn.formulations.extended import ActuatorKinematics, TaskSpace, register, specification
from pmdyn.mechanisms.three_rpr import description as m3

TOP = Path(__file__).resolve().parents[1]
X0 = np.array([0.05, -0.05, 0.1])               # a 3-RPR pose inside the workspace (m, m, rad)
XD0 = np.array([0.1, -0.2, 0.3])
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler: no compiled path to compare")


class Captured(Exception):
    """Raised by a patched cache or generator: the key it was given is ``args[0]``."""


def _capture(*_args, **_kw):
    raise Captured(_args[0])


def _key_of(fn, *args, **kw):
    with pytest.raises(Captured) as info:
        fn(*args, **kw)
    return info.value.args[0]


# ---- variants of the 3-RPR's closed-form IK ---------------------------------------------------------------
def ik_original():
    return m3.inverse_kinematics()


def ik_branch():
    """The other solution of the same constraints: negative leg lengths, the opposite directions (a different,
    still valid closed form; the rods' centres of mass move, so the accelerations change)."""
    values, guards = m3.inverse_kinematics()
    out = {}
    for c, e in values.items():
        if c.name.startswith("rho"):
            out[c] = -e
        else:
            y, x = e.args
            out[c] = sp.atan2(-y, -x)
    return out, guards


def ik_guard(threshold):
    """The original closed form with its guards moved: a leg must be longer than ``threshold`` (m)."""
    def inverse_kinematics():
        values, guards = m3.inverse_kinematics()
        return values, [(i, "length", e - threshold) for i, _, e in guards]
    return inverse_kinematics


REACH = sp.Symbol("rho_max", real=True)


def ik_limit():
    """A run-time limit: every leg at most ``rho_max`` long (its value from :func:`reach`)."""
    values, guards = m3.inverse_kinematics()
    rho = [values[c] for c in values if c.name.startswith("rho")]
    return values, guards + [(i + 1, "reach", REACH - r) for i, r in enumerate(rho)]


def copy(name, **changes):
    """A copy of the 3-RPR's specification under a new name, with the generated closed form as its numeric IK
    (no hand-written configuration), registered."""
    base = specification("3rpr")
    return register(dataclasses.replace(base, name=name, configuration=None, **changes), replace=True)


def _both(spec, x=X0, xd=XD0, **kw):
    """(compiled accelerations or error, numpy accelerations or error) at (x, xd)."""
    out = []
    for compiled in (True, False):
        try:
            form = TaskSpace(spec, compiled=compiled, **kw)
            assert form.compiled is compiled
            out.append(form.rhs(0.25, np.r_[x, xd])[len(x):])
        except (KinematicsError, SingularityError) as exc:
            out.append(exc)
    return out


def _same(a, b):
    if isinstance(a, Exception) or isinstance(b, Exception):
        assert type(a) is type(b), (a, b)
        assert str(a) == str(b)
        return
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-10)


# ---- keys: canonical text, process independence -------------------------------------------------------
def test_text_is_canonical_and_refuses_what_has_no_canonical_form():
    x, y = sp.symbols("x y", real=True)
    assert keys.text([x + y, 1, 2.5, "a", None]) == keys.text([y + x, 1, 2.5, "a", None])
    assert keys.text(sp.Symbol("x")) != keys.text(x)              # assumptions are part of a symbol
    assert keys.text(sp.Integer(1)) != keys.text(sp.Float(1.0))
    assert keys.text([1, 2]) != keys.text([2, 1])
    assert keys.text({x: 1}) != keys.text({y: 1})
    with pytest.raises(TypeError):
        keys.text(object())


def test_every_key_input_changes_the_key():
    x = sp.Symbol("x", real=True)
    base = keys.key("k", [sp.sin(x)], generators=(keys,), cc=None, flags=("-O2",))
    assert base == keys.key("k", [sp.sin(x)], generators=(keys,), cc=None, flags=("-O2",))
    for other in (keys.key("j", [sp.sin(x)], generators=(keys,), flags=("-O2",)),
                  keys.key("k", [sp.cos(x)], generators=(keys,), flags=("-O2",)),
                  keys.key("k", [sp.sin(x)], generators=(driver,), flags=("-O2",)),
                  keys.key("k", [sp.sin(x)], generators=(keys,), flags=("-O3",)),
                  keys.key("k", [sp.sin(x)], generators=(keys,), cc=sys.executable, flags=("-O2",))):
        assert other != base


def test_kernel_key_covers_name_inputs_backend_and_compiler():
    x, y = sp.symbols("x y", real=True)
    base = kernel_key("content", "f", [("x", [x])], "c", "/usr/bin/cc")
    assert base == kernel_key("content", "f", [("x", [x])], "c", "/usr/bin/cc")
    for other in (kernel_key("other", "f", [("x", [x])], "c", "/usr/bin/cc"),
                  kernel_key("content", "g", [("x", [x])], "c", "/usr/bin/cc"),
                  kernel_key("content", "f", [("x", [y])], "c", "/usr/bin/cc"),
                  kernel_key("content", "f", [("x", [x])], "python", None),
                  kernel_key("content", "f", [("x", [x])], "c", sys.executable)):
        assert other != base


def test_generator_sources_are_hashed_from_their_text(tmp_path):
    mod = tmp_path / "gen_mod.py"
    mod.write_text("A = 1\n")
    sys.path.insert(0, str(tmp_path))
    try:
        import gen_mod
        k1 = keys.sources(gen_mod)
        keys._file_digest.cache_clear()
        mod.write_text("A = 2\n")
        assert keys.sources(gen_mod) != k1
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("gen_mod", None)
        keys._file_digest.cache_clear()


_CHILD = textwrap.dedent("""
    import json, sys
    import sympy as sp
    from pmdyn.codegen import keys
    from pmdyn.formulations import extended
    from pmdyn.formulations.extended import ActuatorKinematics, TaskSpace, task_projection
    x = sp.Symbol("x", real=True)
    form = TaskSpace("3rpr", compiled=False)
    kin = ActuatorKinematics("3rpr")
    out = dict(expr=keys.key("demo", [sp.atan2(x, 1 - x) ** 2, {"a": (1, 2.5)}]),
               model=form.model.key, kinematics=kin.key,
               ik=keys.ik_fingerprint(form.spec.inverse_kinematics))
    if "--compiled" in sys.argv:
        kern = extended.task_kernel(form.model, form.projection, form.spec.inverse_kinematics)
        out["reduced"] = None if kern is None else kern.entry.name
    print(json.dumps(out))
""")


def _child(*args, env=None):
    res = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True,
                         env=dict(os.environ, PMDYN_PROGRESS="0", **(env or {})), timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_the_same_inputs_give_the_same_keys_in_a_new_process():
    x = sp.Symbol("x", real=True)
    form = TaskSpace("3rpr", compiled=False)
    here = dict(expr=keys.key("demo", [sp.atan2(x, 1 - x) ** 2, {"a": (1, 2.5)}]), model=form.model.key,
                kinematics=ActuatorKinematics("3rpr").key, ik=keys.ik_fingerprint(form.spec.inverse_kinematics))
    args = ()
    if compiler() is not None:
        kern = extended.task_kernel(form.model, form.projection, form.spec.inverse_kinematics)
        here["reduced"] = None if kern is None else kern.entry.name
        args = ("--compiled",)
    assert _child(*args, env=dict(PYTHONHASHSEED="123")) == here


# ---- per kernel kind: every input changes the key ---------------------------------------------------------
def test_model_key_follows_the_description_and_the_options():
    a = Model(m3.mechanism(), backend="python")
    assert a.key == Model(m3.mechanism(), backend="python").key
    assert Model(m3.mechanism(name="other"), backend="python").key != a.key
    assert Model(m3.mechanism(), angular="three_point", backend="python").key != a.key


@pytest.fixture
def reduced_keys(monkeypatch):
    """task_kernel's on-disk key (the call stops before anything is generated)."""
    monkeypatch.setattr(reduced, "_LOADED", {})
    monkeypatch.setattr(kernels, "_REDUCED", {})
    monkeypatch.setattr(reduced, "cache", types.SimpleNamespace(load=_capture))
    monkeypatch.setattr(reduced, "compiler", lambda: "/usr/bin/cc")

    def key(ik=ik_original, limits=(), cond_limit=1e12, task=("x", "y", "alpha")):
        form = TaskSpace(copy("keys-reduced", task=task), compiled=False)
        return _key_of(extended.task_kernel, form.model, form.projection, ik, limits, cond_limit)
    yield key
    registry.unregister("keys-reduced")


@needs_cc
def test_reduced_kernel_key_follows_ik_guards_limits_and_options(reduced_keys):
    base = reduced_keys()
    assert reduced_keys() == base
    variants = [reduced_keys(ik=ik_branch), reduced_keys(ik=ik_guard(0.01)), reduced_keys(ik=ik_guard(0.02)),
                reduced_keys(ik=ik_limit, limits=(REACH,)), reduced_keys(cond_limit=1e6),
                reduced_keys(task=("y", "x", "alpha"))]
    assert len({base, *variants}) == 1 + len(variants)


def test_sampler_key_follows_ik_guards_limits_and_indices(monkeypatch):
    monkeypatch.setattr(kernels, "_SAMPLERS", {})
    monkeypatch.setattr(kernels, "sample_kernel", _capture)
    form = TaskSpace("3rpr", compiled=False)

    def key(ik=ik_original, limits=(), act=None):
        act = form.actuated_index if act is None else act
        return _key_of(extended.task_sampler, form.model, form.projection, ik, form.task_index, act, limits)
    base = key()
    assert key() == base
    variants = [key(ik_branch), key(ik_guard(0.01)), key(ik_limit, (REACH,)), key(act=form.actuated_index[::-1])]
    assert len({base, *variants}) == 1 + len(variants)


def test_actuator_kinematics_key_follows_ik_guards_and_limits(monkeypatch):
    monkeypatch.setattr(kernels, "generate", _capture)

    def key(**changes):
        return _key_of(ActuatorKinematics, dataclasses.replace(specification("3rpr"), name="keys-kin", **changes))
    base = key()
    assert key() == base
    variants = [key(inverse_kinematics=ik_branch), key(inverse_kinematics=ik_guard(0.01)),
                key(inverse_kinematics=ik_limit, limits=lambda: (REACH,)), key(actuated=("rho_2", "rho_1", "rho_3"))]
    assert len({base, *variants}) == 1 + len(variants)


def test_classical_task_map_key_follows_the_ik(monkeypatch):
    from pmdyn.mechanisms.srspm import classical as sc
    from pmdyn.mechanisms.srspm import description as ms
    monkeypatch.setattr(sc, "_TASK_MAPS", {})
    monkeypatch.setattr(sc, "generate", _capture)
    fake = type("M", (), {})()
    fake.key, fake.kernel = "model-content", type("K", (), {"kind": "c"})()
    fake.mechanism = type("Mech", (), {"coordinates": list(sp.symbols("a b c", real=True)),
                                       "parameters": list(sp.symbols("p q", real=True))})()
    base = _key_of(sc.task_map_kernel, fake)
    assert _key_of(sc.task_map_kernel, fake) == base
    values, guards = ms.inverse_kinematics()
    monkeypatch.setattr(sc, "inverse_kinematics", lambda: (values, guards[:-1]))
    assert _key_of(sc.task_map_kernel, fake) != base
    fake.key = "another model"
    assert len({base, _key_of(sc.task_map_kernel, fake)}) == 2


def test_twist_inverse_key_follows_the_ik_and_options(monkeypatch):
    from pmdyn.mechanisms.srspm import inverse_ne
    from pmdyn.mechanisms.srspm import description as ms
    monkeypatch.setattr(inverse_ne, "cache", types.SimpleNamespace(load=_capture))
    task = type("T", (), {})()
    task.model = type("M", (), {"key": "model-content"})()
    base = _key_of(inverse_ne._generated, task)
    assert _key_of(inverse_ne._generated, task) == base
    variants = [_key_of(inverse_ne._generated, task, "newton"), _key_of(inverse_ne._generated, task, zero=("m_p",))]
    values, guards = ms.inverse_kinematics()
    monkeypatch.setattr(inverse_ne, "inverse_kinematics", lambda: (values, guards[1:]))
    variants.append(_key_of(inverse_ne._generated, task))
    assert len({base, *variants}) == 1 + len(variants)


def test_driver_library_key_follows_its_sources_flags_and_compiler(monkeypatch):
    monkeypatch.setattr(driver, "_LIB", {})
    monkeypatch.setattr(driver, "cache", types.SimpleNamespace(load=_capture))
    monkeypatch.setattr(driver, "compiler", lambda: "/usr/bin/cc")
    monkeypatch.setattr(driver, "_gsl_flags", lambda: (["-I/x"], ["-lgsl"], "2.7"))

    def key():
        driver._LIB.clear()
        return _key_of(driver.library)
    base = key()
    assert key() == base
    variants = []
    monkeypatch.setattr(driver, "_gsl_flags", lambda: (["-I/y"], ["-lgsl"], "2.7"))
    variants.append(key())
    monkeypatch.setattr(driver, "compiler", lambda: sys.executable)
    variants.append(key())
    real = driver._source
    monkeypatch.setattr(driver, "_source", lambda name: real(name) + ("\n/* edited */" if name == "tracked.c" else ""))
    variants.append(key())
    assert len({base, *variants}) == 1 + len(variants)


def test_control_library_key_follows_its_source_and_compiler(monkeypatch):
    monkeypatch.setattr(control, "_LIBRARY", [])
    monkeypatch.setattr(control, "cache", types.SimpleNamespace(load=_capture))
    monkeypatch.setattr(control, "compiler", lambda: "/usr/bin/cc")
    base = _key_of(control.library)
    assert _key_of(control.library) == base
    src = control.source()
    monkeypatch.setattr(control, "source", lambda: src + "\n/* edited */\n")
    edited = _key_of(control.library)
    monkeypatch.setattr(control, "compiler", lambda: sys.executable)
    assert len({base, edited, _key_of(control.library)}) == 3


def test_body_frames_key_follows_the_description(monkeypatch):
    from pmdyn.viz import mechanism as vm
    monkeypatch.setattr(vm, "generate", _capture)
    base = _key_of(vm.BodyFrames, "3rpr")
    assert _key_of(vm.BodyFrames, "3rpr") == base
    other = dataclasses.replace(specification("3rpr"), name="keys-frames",
                                mechanism=lambda **kw: m3.mechanism(name="keys-frames"))
    assert _key_of(vm.BodyFrames, other) != base


def test_memos_are_keyed_by_content_not_by_name():
    first = extended.extended_model(copy("keys-memo"))
    second = extended.extended_model(copy("keys-memo", mechanism=lambda **kw: m3.mechanism(name="keys-memo")))
    assert first.key != second.key
    assert extended.extended_model(specification("keys-memo")) is second
    registry.unregister("keys-memo")


# ---- done when: edit a registered mechanism, get the edited numbers on the compiled path ------------------
EDITS = [
    ("original", dict(inverse_kinematics=ik_original)),
    ("ik", dict(inverse_kinematics=ik_branch)),
    ("guard", dict(inverse_kinematics=ik_guard(0.6))),                 # refuses X0: every leg is shorter
    ("limit", dict(inverse_kinematics=ik_limit, limits=lambda: (REACH,),
                   limit_values=lambda params: np.array([0.3]))),      # refuses X0
    ("limit-value", dict(inverse_kinematics=ik_limit, limits=lambda: (REACH,),
                         limit_values=lambda params: np.array([5.0]))),
]


def _run_edits(name):
    out = {}
    for label, changes in EDITS:
        spec = copy(name, **changes)
        out[label] = _both(spec)
    spec = copy(name)
    out["cond_limit"] = _both(spec, cond_limit=1.5)                   # a projection option baked into the kernel
    return out


@needs_cc
def test_edited_mechanism_gives_the_edited_numbers_on_the_compiled_path():
    got = _run_edits("keys-edited")
    for label, (fast, slow) in got.items():
        _same(fast, slow)
    original = got["original"][0]
    assert not isinstance(original, Exception)
    assert np.abs(got["ik"][0] - original).max() > 1e-3                 # the other branch's numbers
    assert isinstance(got["guard"][0], KinematicsError) and "(length)" in str(got["guard"][0])
    assert isinstance(got["limit"][0], KinematicsError) and "(reach)" in str(got["limit"][0])
    np.testing.assert_allclose(got["limit-value"][0], original, rtol=0, atol=1e-10)
    assert isinstance(got["cond_limit"][0], SingularityError) and "block" in str(got["cond_limit"][0])
    registry.unregister("keys-edited")


_EDIT_CHILD = textwrap.dedent("""
    import json, sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    import test_keys as tk
    out = {}
    for label in sys.argv[2].split(","):
        changes = dict(tk.EDITS)[label] if label != "cond_limit" else {}
        fast, slow = tk._both(tk.copy("keys-child", **changes), **(dict(cond_limit=1.5) if label == "cond_limit" else {}))
        tk._same(fast, slow)
        out[label] = str(fast) if isinstance(fast, Exception) else fast.tolist()
    print(json.dumps(out))
""")


@needs_cc
def test_edited_mechanism_across_processes_sharing_a_cache(tmp_path):
    """One process runs the original (its kernels land in the shared cache); the next runs the edits on that
    cache: each gets its own numbers, equal to its numpy path's."""
    env = dict(os.environ, PMDYN_CACHE_DIR=str(tmp_path), PMDYN_PROGRESS="0")

    def child(labels):
        res = subprocess.run([sys.executable, "-c", _EDIT_CHILD, str(TOP / "tests"), ",".join(labels)],
                             capture_output=True, text=True, env=env, timeout=900)
        assert res.returncode == 0, res.stderr[-3000:]
        return json.loads(res.stdout.strip().splitlines()[-1])

    first = child(["original"])
    second = child(["ik", "guard", "limit", "cond_limit", "original"])
    assert second["original"] == first["original"]
    assert np.abs(np.array(second["ik"]) - np.array(first["original"])).max() > 1e-3
    assert "(length)" in second["guard"] and "(reach)" in second["limit"] and "block" in second["cond_limit"]


# ---- one error per failure --------------------------------------------------------------------------------
def _messages(spec, params, x):
    """The error of each path at an unreachable pose x: initial_state, rhs and inverse dynamics, compiled and
    numpy."""
    out = []
    xd = np.zeros(len(x))
    for compiled in (True, False):
        form = TaskSpace(spec, params, compiled=compiled)
        for call in (lambda: form.initial_state(x), lambda: form.rhs(0.5, np.r_[x, xd]),
                     lambda: form.inverse_dynamics(0.5, x, xd, xd)):
            with pytest.raises(KinematicsError) as info:
                call()
            out.append(str(info.value))
    return out


def test_a_pose_outside_the_workspace_is_the_same_error_on_every_path_3rpr():
    params = m3.ThreeRPRParameters.example()
    bad = np.r_[params.base_points[0] - params.platform_points[0], 0.0]       # leg 1 of zero length
    msgs = _messages("3rpr", params, bad)
    assert len(set(msgs)) == 1, msgs
    assert msgs[0].startswith("3rpr: the pose is outside the workspace: leg 1 (length) fails")
    assert "guard 0" not in msgs[0]


def test_a_pose_outside_the_workspace_is_the_same_error_on_every_path_srspm():
    from pmdyn import SRSPMParameters
    params = SRSPMParameters.thesis().replace(stroke=(0.9, 1.6))
    msgs = _messages("srspm", params, np.array([0, 0, 2.5, 0, 0, 0.0]))
    assert len(set(msgs)) == 1, msgs
    assert "leg 1 (stroke_max) fails" in msgs[0]


def test_simulate_refuses_an_unreachable_x0_where_it_is_given():
    from pmdyn import simulate
    params = m3.ThreeRPRParameters.example()
    bad = np.r_[params.base_points[0] - params.platform_points[0], 0.0]
    with pytest.raises(KinematicsError, match=r"leg 1 \(length\)"):
        simulate(bad, model="3rpr", params=params, t_end=0.1)


@needs_cc
def test_the_compiled_path_words_its_own_findings_like_the_numpy_path(monkeypatch):
    """Where only the compiled path fails (round-off at the edge of a guard or of the condition limit), its error
    is worded as the numpy path's: the leg and the guard; the block, its condition number, time and pose."""
    form = TaskSpace("3rpr")
    if not form.compiled:
        pytest.skip("no compiled path")
    y = np.r_[X0, XD0]
    monkeypatch.setattr(form, "_accelerations", lambda t, y: None)     # the numpy path accepts the state
    form.reduced.info[:] = [2.0, np.inf, 0.0, 0.0]
    with pytest.raises(SingularityError) as info:
        form._fail(reduced.BLOCK_SINGULAR, 0.125, y)
    msg = str(info.value)
    assert msg.startswith("J_y is singular at t = 0.125 s (pose [") and "block 3 has condition number inf" in msg
    assert "info =" not in msg and info.value.cond == np.inf
    form.reduced.info[:] = [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(KinematicsError, match=r"3rpr: the pose is outside the workspace: leg 2 \(length\) fails "
                                              r"at t = 0.125 s"):
        form._fail(reduced.GUARD, 0.125, y)


def test_an_exactly_singular_block_is_named_on_the_numpy_path():
    from pmdyn.formulations.constrained import BlockSolver
    J = np.zeros((4, 4))
    J[:2, :2] = [[1.0, 1.0], [0.0, 1.0]]
    J[2:, 2:] = [[1.0, 2.0], [2.0, 4.0]]
    solver = BlockSolver(*np.nonzero(J), 4, np.arange(4))
    if not solver.batched:
        pytest.skip("a solver without equal blocks")
    with pytest.raises(SingularityError, match=r"J_y is singular at here: block 2 has condition number inf"):
        solver.inverse(J, " at here")
