"""Tests of pmdyn.mechanisms.srspm.parameters against conventions §1, §2 and §8 (book Appendix D).

Reference numbers are the values printed in conventions §1, §2 and §8 (book Appendix D); each is compared
with half a unit in its last printed digit (e.g. 5e-5 for 4 d.p.), plus 1e-12 for floating-point rounding.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from pmdyn.errors import ParameterError
from pmdyn.mechanisms.srspm.parameters import FORMAT_TAG, SRSPMParameters, semi_regular_vertices

READINGS = ["companion", "table-labels", "steel-plate", "consistent-plate"]
FIELDS = [f.name for f in dataclasses.fields(SRSPMParameters)]


def half_unit(decimals):
    """Tolerance for a value printed with ``decimals`` decimal places."""
    return 0.5 * 10.0 ** (-decimals) + 1e-12


def assert_printed(actual, printed, decimals):
    """``actual`` agrees with values printed to ``decimals`` places (per entry if ``decimals`` is a list)."""
    actual, printed = np.asarray(actual), np.asarray(printed)
    tol = 0.5 * 10.0 ** (-np.asarray(decimals, dtype=float)) + 1e-12
    err = np.abs(actual - printed)
    assert np.all(err <= tol), f"actual {actual} vs printed {printed}: errors {err} > {tol}"


@pytest.fixture
def companion():
    return SRSPMParameters.thesis()


# ---------------------------------------------------------------------------------------------- geometry
def test_vertices_match_conventions_section_1(companion):
    base = [(0.7326, 0.6807), (0.2232, 0.9748), (-0.9558, 0.2941), (-0.9558, -0.2941), (0.2232, -0.9748),
            (0.7326, -0.6807)]
    plat = [(0.5368, 0.2206), (-0.0774, 0.5751), (-0.4594, 0.3546), (-0.4594, -0.3546), (-0.0774, -0.5751),
            (0.5368, -0.2206)]
    assert_printed(companion.base_points[:, :2], base, 4)
    # conventions §1 prints a_{l,1,x} = a_{l,6,x} = 0.5368, but r_t cos(pi/3 - gamma_t) = 0.536747, which is
    # 0.5367 to 4 d.p.; 0.5368 is the double rounding 0.536747 -> 0.53675 -> 0.5368. Check those two against
    # the 5-d.p. intermediate instead, everything else at half a unit of the 4th decimal.
    plat = np.array(plat)
    x16 = companion.platform_points[[0, 5], 0]
    assert_printed(x16, [0.53675, 0.53675], 5)
    assert np.all(np.abs(x16 - 0.5368) > half_unit(4))  # the printed value is indeed off: keep this noted
    mask = np.ones((6, 2), bool)
    mask[[0, 5], 0] = False
    assert_printed(companion.platform_points[:, :2][mask], plat[mask], 4)
    assert np.all(companion.base_points[:, 2] == 0.0)
    assert np.all(companion.platform_points[:, 2] == 0.0)


@pytest.mark.parametrize("r, gamma", [(1.0, 0.2985), (0.5803, 0.6573), (0.6, 0.4040437218)])
def test_vertex_polar_angles_and_radius(r, gamma):
    # conventions §1: polar angles pi/3 -+ gamma, pi -+ gamma, 5pi/3 -+ gamma, all at radius r
    v = semi_regular_vertices(r, gamma)
    expected = np.array([np.pi / 3 - gamma, np.pi / 3 + gamma, np.pi - gamma, np.pi + gamma,
                         5 * np.pi / 3 - gamma, 5 * np.pi / 3 + gamma])
    angle = np.arctan2(v[:, 1], v[:, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (angle - expected))), 0.0, atol=1e-13)
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), r, rtol=1e-14)


def test_coplanar_leg_length(companion):
    # conventions §1: coplanar platform (z = 0, R = I) gives |b_i - a_{l,i}| = 0.50006 (5 d.p.)
    dist = np.linalg.norm(companion.base_points - companion.platform_points, axis=1)
    np.testing.assert_allclose(dist, 0.50006, rtol=0, atol=half_unit(5))


def test_semi_regular_refuses_explicit_points(companion):
    other = {k: v for k, v in companion.as_dict().items() if k not in ("base_points", "platform_points")}
    with pytest.raises(ParameterError, match="base_points"):
        SRSPMParameters.semi_regular(1.0, 0.5, 0.3, 0.6, base_points=companion.base_points, **other)
    p = SRSPMParameters.semi_regular(1.0, 0.5803, 0.2985, 0.6573, **other)
    assert p == companion


# ---------------------------------------------------------------------------------------------- masses
def test_companion_masses_and_inertias(companion):
    p = companion
    assert p.rod_mass == pytest.approx(11.34042, abs=half_unit(5))
    assert p.cylinder_mass == pytest.approx(1.157186, abs=half_unit(6))
    assert_printed(np.diag(p.rod_inertia), [2.127198, 2.127198, 0.0017365], [6, 6, 7])
    assert_printed(np.diag(p.cylinder_inertia), [0.0243124, 0.0243124, 0.00040863], [7, 7, 8])
    for inertia in (p.rod_inertia, p.cylinder_inertia, p.platform_inertia):
        assert np.all(inertia == np.diag(np.diag(inertia)))
    assert p.platform_mass == 0.20339
    np.testing.assert_array_equal(np.diag(p.platform_inertia), [1.17172, 1.17172, 2.343101])
    assert (p.rod_com, p.rod_length, p.cylinder_com, p.cylinder_length) == (0.75, 1.5, 0.25, 0.5)
    assert p.gravity == 9.8 and p.stroke is None


def test_thesis_table_a1_rounded_values(companion):
    # Table A.1 prints the leg inertias with 4-5 decimals; they must agree with the formulas.
    assert_printed(np.diag(companion.rod_inertia)[:2], [2.1272, 2.1272], 4)
    assert_printed(np.diag(companion.cylinder_inertia)[:2], [0.02431, 0.02431], 5)
    # I_lazz = 0.0017365 and I_lbzz = 0.00040863 are truncated in the table (0.00173, 0.00040), not rounded
    # (0.00174, 0.00041): compare those with one unit of the last printed digit.
    assert 0 <= companion.rod_inertia[2, 2] - 0.00173 < 1e-5
    assert 0 <= companion.cylinder_inertia[2, 2] - 0.00040 < 1e-5


def test_table_labels_swaps_masses_only(companion):
    t = SRSPMParameters.thesis("table-labels")
    assert t.rod_mass == companion.cylinder_mass and t.cylinder_mass == companion.rod_mass
    assert t.cylinder_mass == pytest.approx(11.3404, abs=half_unit(4))  # paired with l_b = 0.5 in Table A.1
    assert t.rod_mass == pytest.approx(1.15719, abs=half_unit(5))       # paired with l_a = 1.5
    for name in ("rod_inertia", "cylinder_inertia", "platform_inertia", "base_points", "platform_points"):
        np.testing.assert_array_equal(getattr(t, name), getattr(companion, name))
    assert (t.rod_com, t.cylinder_com, t.rod_length, t.cylinder_length) == (0.75, 0.25, 1.5, 0.5)


def test_steel_plate_reading():
    p = SRSPMParameters.thesis("steel-plate")
    # conventions §2: [C1]/[C11] values
    assert p.rod_mass == pytest.approx(11.61751, abs=half_unit(5))
    assert p.cylinder_mass == pytest.approx(1.185460, abs=half_unit(6))
    assert p.platform_mass == pytest.approx(70.4292, abs=half_unit(4))
    assert_printed(np.diag(p.platform_inertia), [9.8820, 9.8820, 19.7641], 4)
    # legs are the companion formulas with rho 8050: inertias scale with the mass
    c = SRSPMParameters.thesis()
    np.testing.assert_allclose(p.rod_inertia, c.rod_inertia * 8050 / 7858, rtol=1e-14)
    np.testing.assert_allclose(p.cylinder_inertia, c.cylinder_inertia * 8050 / 7858, rtol=1e-14)


def test_consistent_plate_reading():
    p = SRSPMParameters.thesis("consistent-plate")
    r_t = 0.5803
    assert p.platform_mass == 0.20339
    # thin regular hexagon: I_zz = 5/12 m r^2 (= 0.0571 / 2, conventions §8 items 3-4)
    np.testing.assert_allclose(np.diag(p.platform_inertia), [5 / 24 * 0.20339 * r_t**2, 5 / 24 * 0.20339 * r_t**2,
                                                           5 / 12 * 0.20339 * r_t**2], rtol=1e-14)
    assert p.platform_inertia[2, 2] == pytest.approx(0.0571 / 2, abs=1e-4)
    c = SRSPMParameters.thesis()
    assert p.rod_mass == c.rod_mass and p.cylinder_mass == c.cylinder_mass


def test_thesis_gravity_and_bad_reading():
    assert SRSPMParameters.thesis(gravity=9.81).gravity == 9.81
    with pytest.raises(ParameterError, match="reading"):
        SRSPMParameters.thesis("cad")


@pytest.mark.parametrize("reading", READINGS)
def test_every_reading_is_a_physical_body(reading):
    p = SRSPMParameters.thesis(reading)
    for inertia in (p.rod_inertia, p.cylinder_inertia, p.platform_inertia):
        ev = np.linalg.eigvalsh(inertia)
        assert ev[0] > 0
        assert ev[0] + ev[1] >= ev[2] * (1 - 1e-9)


# ---------------------------------------------------------------------------------------------- validation
BAD_VALUES = [
    ("platform_mass", -1.0, r"platform_mass.*-1\.0"),
    ("rod_mass", 0.0, r"rod_mass.*0\.0"),
    ("cylinder_mass", -2.5, r"cylinder_mass.*-2\.5"),
    ("rod_mass", float("nan"), r"rod_mass.*nan"),
    ("gravity", float("inf"), r"gravity.*inf"),
    ("gravity", -9.8, r"gravity.*-9\.8"),
    ("rod_com", -0.1, r"rod_com.*-0\.1"),
    ("cylinder_length", -0.5, r"cylinder_length.*-0\.5"),
    ("rod_length", "1.5", r"rod_length.*'1\.5'"),
    ("platform_mass", True, r"platform_mass.*True"),
    ("platform_mass", [1.0, 2.0], r"platform_mass.*shape"),
    ("rod_inertia", np.diag([1.0, 1.0, -0.1]), r"rod_inertia.*positive definite.*-0\.1"),
    ("rod_inertia", np.diag([1.0, 1.0, 0.0]), r"rod_inertia.*positive definite"),
    ("cylinder_inertia", np.array([[1.0, 0.1, 0], [0, 1.0, 0], [0, 0, 1.0]]), r"cylinder_inertia.*symmetric"),
    # just above the 1e-12 relative symmetry tolerance
    ("rod_inertia", np.array([[1.0, 1e-10, 0], [0, 1.0, 0], [0, 0, 1.5]]), r"rod_inertia.*symmetric"),
    ("platform_inertia", np.diag([1.0, 1.0, 3.0]), r"platform_inertia.*triangle"),
    ("platform_inertia", np.diag([1.0, 1.0, 2.0 + 1e-6]), r"platform_inertia.*triangle"),
    ("platform_inertia", np.diag([1.0, np.nan, 2.0]), r"platform_inertia.*finite.*nan"),
    ("platform_inertia", np.eye(2), r"platform_inertia.*shape"),
    ("base_points", np.zeros((5, 3)), r"base_points.*shape"),
    ("base_points", np.c_[np.linspace(0, 1, 6), np.linspace(0, 2, 6), np.zeros(6)], r"base_points.*collinear"),
    ("platform_points", np.c_[np.linspace(-1, 1, 6), np.zeros(6), np.zeros(6)], r"platform_points.*collinear"),
    ("base_points", np.inf, r"base_points"),
    ("stroke", (1.3, 1.0), r"stroke.*1\.3"),
    ("stroke", (0.0, 1.0), r"stroke"),
    ("stroke", (0.5, float("inf")), r"stroke"),
    ("stroke", (0.5, 1.0, 2.0), r"stroke"),
    ("stroke", "short", r"stroke"),
]


@pytest.mark.parametrize("field, value, pattern", BAD_VALUES, ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD_VALUES)])
def test_validation_errors_name_the_field(companion, field, value, pattern):
    with pytest.raises(ParameterError, match=pattern):
        companion.replace(**{field: value})
    # the constructor path (not only replace) validates too
    kwargs = companion.as_dict()
    kwargs[field] = value
    with pytest.raises(ParameterError, match=field):
        SRSPMParameters(**kwargs)


def test_platform_mass_message_format(companion):
    with pytest.raises(ParameterError) as info:
        companion.replace(platform_mass=-1.0)
    assert str(info.value) == "platform_mass must be > 0 kg, got -1.0"


@pytest.mark.parametrize("field", ["base_points", "platform_points"])
@pytest.mark.parametrize("i, j", [(0, 1), (2, 5)])
def test_duplicate_points_rejected(companion, field, i, j):
    pts = getattr(companion, field).copy()
    pts[j] = pts[i] + 1e-10
    with pytest.raises(ParameterError, match=rf"{field}.*points {i + 1} and {j + 1}"):
        companion.replace(**{field: pts})


def test_nan_in_points(companion):
    pts = companion.platform_points.copy()
    pts[3, 1] = np.nan
    with pytest.raises(ParameterError, match="platform_points.*nan"):
        companion.replace(platform_points=pts)


def test_tolerances_accept_tiny_asymmetry_and_thin_plates(companion):
    # 1e-13 relative asymmetry is rounding, not an error; a thin plate sits exactly on I1 + I2 = I3
    inertia = np.diag([1.0, 1.0, 1.5])
    inertia[0, 1] = 1e-13
    companion.replace(rod_inertia=inertia)
    companion.replace(platform_inertia=np.diag([0.5, 0.5, 1.0]))
    # a stroke and a zero gravity are valid
    p = companion.replace(stroke=[0.6, 1.5], gravity=0)
    assert p.stroke == (0.6, 1.5) and p.gravity == 0.0


def test_frozen_read_only_and_not_aliased(companion):
    with pytest.raises(dataclasses.FrozenInstanceError):
        companion.rod_mass = 1.0
    with pytest.raises(ValueError):
        companion.base_points[0, 0] = 5.0
    src = companion.platform_points.copy()
    p = companion.replace(platform_points=src)
    src[0, 0] = 99.0
    assert p.platform_points[0, 0] != 99.0
    assert p.platform_points.dtype == np.float64 and isinstance(p.rod_mass, float)


def test_replace_and_as_dict(companion):
    p = companion.replace(platform_mass=2.0)
    assert p.platform_mass == 2.0 and companion.platform_mass == 0.20339
    assert p != companion
    with pytest.raises(ParameterError, match="payload"):
        companion.replace(payload=1.0)
    d = companion.as_dict()
    assert list(d) == FIELDS
    d["base_points"][0, 0] = 7.0  # a writable copy
    assert companion.base_points[0, 0] != 7.0
    assert SRSPMParameters(**companion.as_dict()) == companion


def test_equality_and_hash(companion):
    other = SRSPMParameters.thesis()
    assert other == companion and hash(other) == hash(companion)
    assert companion != SRSPMParameters.thesis("steel-plate")
    assert companion != "companion"
    assert len({companion, other, SRSPMParameters.thesis("table-labels")}) == 2


# ---------------------------------------------------------------------------------------------- JSON
def _awkward(p):
    """Parameters whose floats do not have short decimal forms."""
    rng = np.random.default_rng(7)
    base = p.base_points + rng.normal(scale=1e-3, size=(6, 3)) * [1, 1, 0]
    return p.replace(base_points=base, rod_mass=0.1 + 0.2, gravity=9.80665 * (1 + 2**-50),
                     platform_inertia=p.platform_inertia * math.pi, stroke=(1 / 3, math.sqrt(2)), rod_com=1e-300)


@pytest.mark.parametrize("reading", READINGS + ["awkward"])
def test_json_round_trip_is_exact(tmp_path, reading):
    p = _awkward(SRSPMParameters.thesis()) if reading == "awkward" else SRSPMParameters.thesis(reading)
    text = p.to_json()
    doc = json.loads(text)
    assert doc["format"] == FORMAT_TAG and set(doc["units"]) == set(FIELDS)
    assert p.to_json(tmp_path / "p.json") == text
    for source in (text, tmp_path / "p.json", str(tmp_path / "p.json")):
        q = SRSPMParameters.from_json(source)
        for name in FIELDS:
            a, b = getattr(p, name), getattr(q, name)
            if isinstance(a, np.ndarray):
                assert a.tobytes() == b.tobytes(), name
            else:
                assert a == b and type(a) is type(b), name
        assert q == p


def _doc(p):
    return json.loads(p.to_json())


@pytest.mark.parametrize("mutate, pattern", [
    (lambda d: d.pop("rod_mass"), "missing.*rod_mass"),
    (lambda d: d.pop("stroke"), "missing.*stroke"),
    (lambda d: d.update(payload=3.0), "unknown.*payload"),
    (lambda d: d.update(format="pmdyn.srspm-parameters/0"), "format"),
    (lambda d: d.pop("format"), "format"),
    (lambda d: d.update(platform_mass=-1.0), "platform_mass.*-1.0"),
    (lambda d: d.update(rod_inertia=[[1, 0], [0, 1]]), "rod_inertia"),
    (lambda d: d.update(base_points="here"), "base_points"),
], ids=["missing", "missing-stroke", "unknown", "bad-tag", "no-tag", "bad-value", "bad-shape", "bad-type"])
def test_bad_json_rejected(companion, mutate, pattern):
    d = _doc(companion)
    mutate(d)
    with pytest.raises(ParameterError, match=pattern):
        SRSPMParameters.from_json(json.dumps(d))


def test_malformed_json_rejected(companion, tmp_path):
    with pytest.raises(ParameterError, match="malformed"):
        SRSPMParameters.from_json(companion.to_json()[:-5])
    with pytest.raises(ParameterError, match="object"):
        (tmp_path / "list.json").write_text("[1, 2]")
        SRSPMParameters.from_json(tmp_path / "list.json")
    with pytest.raises(ParameterError, match="malformed"):
        SRSPMParameters.from_json('{"format": NaN')
