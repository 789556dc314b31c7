"""Mechanical parameters of the SRSPM (6-UPS Stewart-Gough platform, thesis Ch. 3-6).

The model description is one immutable object, :class:`SRSPMParameters`; everything that changes per
evaluation (pose, velocities) lives elsewhere (``pmdyn.mechanisms.srspm.kinematics``). All quantities are SI
(m, kg, kg m^2, m/s^2).

Geometry (conventions §1): the base U-joint centres ``b_i`` are given in world coordinates (the base plane
is ``z = 0``, ``+z`` up, gravity along ``-z``); the platform spherical joints ``a_{l,i}`` in the platform frame,
whose origin is the hexagon centre (= platform COM). Leg ``i`` joins ``b_i`` to ``a_i`` (no permutation).

Each leg has two bodies (conventions §2): the upper piston *rod* (body "a"), whose COM lies ``rod_com``
below the platform joint along the leg, and the lower *cylinder* (body "b"), whose COM lies
``cylinder_com`` above the base joint. Their inertias are about their own COM in the leg frame
``R_y(phi) R_x(psi)`` whose ``z`` axis runs along the leg.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from pmdyn.errors import ParameterError

from ...data import CAD_PLATFORM_INERTIA, CAD_PLATFORM_MASS
from ...description import serial
from ...description.geometry import semi_regular_vertices, solid_cylinder, tube

__all__ = ["SRSPMParameters", "semi_regular_vertices", "FORMAT_TAG"]

FORMAT_TAG = "pmdyn.srspm-parameters/1"

# Units written next to the values in the JSON file (informational; they are not parsed).
_UNITS = {
    "base_points": "m (world frame)",
    "platform_points": "m (platform frame)",
    "rod_mass": "kg",
    "rod_inertia": "kg m^2 (about rod COM, leg frame)",
    "rod_com": "m (from platform joint a_i towards b_i)",
    "rod_length": "m",
    "cylinder_mass": "kg",
    "cylinder_inertia": "kg m^2 (about cylinder COM, leg frame)",
    "cylinder_com": "m (from base joint b_i towards a_i)",
    "cylinder_length": "m",
    "platform_mass": "kg",
    "platform_inertia": "kg m^2 (about platform centre, body frame)",
    "gravity": "m/s^2 (magnitude, acts along -z)",
    "stroke": "m (l_min, l_max) or null",
}

_FIELDS = tuple(_UNITS)
_ARRAY_FIELDS = ("base_points", "platform_points", "rod_inertia", "cylinder_inertia", "platform_inertia")
_SCALAR_FIELDS = ("rod_mass", "rod_com", "rod_length", "cylinder_mass", "cylinder_com", "cylinder_length",
                  "platform_mass", "gravity")

# Thresholds of the geometric checks (m, or relative).
_MIN_POINT_DISTANCE = 1e-9   # m: two joints closer than this are the same joint
_COLLINEAR_RTOL = 1e-9       # second singular value / first of the centred points
_SYMMETRY_RTOL = 1e-12       # |I - I^T| relative to max |I|
_TRIANGLE_RTOL = 1e-9        # thin plates sit exactly on I1 + I2 = I3; allow rounding below it

# Companion-code material and tube data (conventions §2), SI.
_STEEL_RHO = 7858.0          # kg/m^3, all SRSPM notebooks except [C1]/[C11]
_STEEL_RHO_C1 = 8050.0       # kg/m^3, [C1]/[C11]
_R_OUTER = 0.04 / 2          # m, cylinder tube outer radius
_R_INNER = 0.035 / 2         # m, tube inner radius = rod radius
_L_ROD = 1.5                 # m, l_a
_L_CYL = 0.5                 # m, l_b
_PLATE_THICKNESS = 0.01      # m, [C1]/[C11] steel plate
# Thesis Table A.1 geometry.
_THESIS_GEOMETRY = dict(r_b=1.0, r_t=0.5803, gamma_b=0.2985, gamma_t=0.6573)


def _fmt(value):
    """Short text of a bad value for an error message."""
    if isinstance(value, np.ndarray):
        return np.array2string(value, precision=6, separator=", ").replace("\n", "")
    return repr(value)


@dataclass(frozen=True, eq=False)
class SRSPMParameters:
    """Mechanical parameters of the SRSPM (SI units), immutable and validated.

    Parameters
    ----------
    base_points : array_like, shape (6, 3)
        World coordinates of the base U-joint centres ``b_i`` (m); the thesis has them in ``z = 0``.
    platform_points : array_like, shape (6, 3)
        Platform-frame coordinates ``a_{l,i}`` of the spherical joints (m); the frame origin is the
        hexagon centre, which is also the platform COM.
    rod_mass : float
        Mass of each upper piston rod, body "a" (kg).
    rod_inertia : array_like, shape (3, 3)
        Rod inertia about its COM in the leg frame, ``z`` along the leg (kg m^2).
    rod_com : float
        Distance of the rod COM from the platform joint ``a_i``, measured towards the base (m).
    rod_length : float
        Rod length ``l_a`` (m).
    cylinder_mass : float
        Mass of each lower cylinder, body "b" (kg).
    cylinder_inertia : array_like, shape (3, 3)
        Cylinder inertia about its COM in the leg frame (kg m^2).
    cylinder_com : float
        Distance of the cylinder COM from the base joint ``b_i`` along the leg (m).
    cylinder_length : float
        Cylinder length ``l_b`` (m).
    platform_mass : float
        Platform mass (kg).
    platform_inertia : array_like, shape (3, 3)
        Platform inertia about its centre in the body frame (kg m^2).
    gravity : float
        Magnitude of the gravitational acceleration (m/s^2); it acts along ``-z``.
    stroke : (float, float) or None
        Leg-length limits ``(l_min, l_max)`` (m) checked by the IK, or None (only ``l > 0`` is required).

    Raises
    ------
    ParameterError
        If any field is malformed or unphysical; the message names the field and the bad value.

    Notes
    -----
    Arrays are stored as read-only float64 copies. Equality compares every field exactly; the hash is
    consistent with it, so an instance can key a cache.

    Examples
    --------
    >>> from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
    >>> P = SRSPMParameters.thesis()
    >>> P.base_points.shape, P.gravity
    ((6, 3), 9.8)
    >>> SRSPMParameters.from_json(P.to_json()) == P
    True
    """

    base_points: np.ndarray
    platform_points: np.ndarray
    rod_mass: float
    rod_inertia: np.ndarray
    rod_com: float
    rod_length: float
    cylinder_mass: float
    cylinder_inertia: np.ndarray
    cylinder_com: float
    cylinder_length: float
    platform_mass: float
    platform_inertia: np.ndarray
    gravity: float
    stroke: tuple | None = None

    # ------------------------------------------------------------------ validation
    def __post_init__(self):
        set_ = object.__setattr__  # the dataclass is frozen; normalising the fields is part of construction
        for name, shape in (("base_points", (6, 3)), ("platform_points", (6, 3)), ("rod_inertia", (3, 3)),
                            ("cylinder_inertia", (3, 3)), ("platform_inertia", (3, 3))):
            set_(self, name, self._array(name, getattr(self, name), shape))
        for name in _SCALAR_FIELDS:
            set_(self, name, self._scalar(name, getattr(self, name)))

        for name in ("rod_mass", "cylinder_mass", "platform_mass"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"{name} must be > 0 kg, got {getattr(self, name)!r}")
        for name in ("rod_com", "rod_length", "cylinder_com", "cylinder_length"):
            if not getattr(self, name) >= 0.0:
                raise ParameterError(f"{name} must be >= 0 m, got {getattr(self, name)!r}")
        if not self.gravity >= 0.0:
            raise ParameterError(f"gravity must be >= 0 m/s^2 (it is a magnitude along -z), got {self.gravity!r}")
        for name in ("rod_inertia", "cylinder_inertia", "platform_inertia"):
            self._check_inertia(name, getattr(self, name))
        for name in ("base_points", "platform_points"):
            self._check_points(name, getattr(self, name))
        set_(self, "stroke", self._stroke(self.stroke))

    @staticmethod
    def _array(name, value, shape):
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as exc:  # ragged nesting
            raise ParameterError(f"{name} must be a float array of shape {shape}, got {value!r}") from exc
        # Reject strings and booleans: numpy would silently parse "1.5" or map True to 1.0.
        if raw.dtype.kind not in "iuf":
            raise ParameterError(f"{name} must be a real array of shape {shape}, got {value!r}")
        a = np.array(raw, dtype=float)  # a copy: the caller's array must not alias our read-only field
        if a.shape != shape:
            raise ParameterError(f"{name} must have shape {shape}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"{name} must be finite, got {_fmt(a)}")
        a.flags.writeable = False
        return a

    @staticmethod
    def _scalar(name, value):
        try:
            a = np.asarray(value)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"{name} must be a real number, got {value!r}") from exc
        if a.dtype.kind not in "iuf":  # no strings, booleans or None
            raise ParameterError(f"{name} must be a real number, got {value!r}")
        if a.shape != ():
            raise ParameterError(f"{name} must be a scalar, got shape {a.shape}")
        v = float(a)
        if not np.isfinite(v):
            raise ParameterError(f"{name} must be finite, got {v!r}")
        return v

    @staticmethod
    def _check_inertia(name, inertia):
        scale = np.max(np.abs(inertia))
        asym = np.max(np.abs(inertia - inertia.T))
        if asym > _SYMMETRY_RTOL * scale:
            raise ParameterError(f"{name} must be symmetric (|I - I^T| = {asym:.3g} kg m^2), got {_fmt(inertia)}")
        moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
        if not moments[0] > 0.0:
            raise ParameterError(
                f"{name} must be positive definite, got principal moments {_fmt(moments)} kg m^2 for {_fmt(inertia)}")
        # eigvalsh sorts ascending, so I1 + I2 >= I3 for the largest I3 covers every permutation.
        if moments[0] + moments[1] < moments[2] * (1.0 - _TRIANGLE_RTOL):
            raise ParameterError(
                f"{name} violates the triangle inequality of a rigid body (I1 + I2 >= I3): principal moments "
                f"{_fmt(moments)} kg m^2")

    @staticmethod
    def _check_points(name, pts):
        diff = pts[:, None, :] - pts[None, :, :]
        dist = np.sqrt(np.sum(diff**2, axis=-1))
        iu = np.triu_indices(6, k=1)
        k = int(np.argmin(dist[iu]))
        if dist[iu][k] <= _MIN_POINT_DISTANCE:
            i, j = iu[0][k] + 1, iu[1][k] + 1
            raise ParameterError(
                f"{name} must be distinct: points {i} and {j} are {dist[iu][k]:.3g} m apart, got {_fmt(pts)}")
        sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
        if sv[1] <= _COLLINEAR_RTOL * sv[0]:
            raise ParameterError(f"{name} must not be collinear, got {_fmt(pts)}")

    @staticmethod
    def _stroke(stroke):
        if stroke is None:
            return None
        try:
            a = np.asarray(stroke)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"stroke must be (l_min, l_max) in m or None, got {stroke!r}") from exc
        if a.shape != (2,) or a.dtype.kind not in "iuf":
            raise ParameterError(f"stroke must be (l_min, l_max) in m or None, got {stroke!r}")
        lo, hi = float(a[0]), float(a[1])
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise ParameterError(f"stroke must satisfy 0 < l_min < l_max (finite, m), got {(lo, hi)!r}")
        return (lo, hi)

    # ------------------------------------------------------------------ equality
    def __eq__(self, other):
        if not isinstance(other, SRSPMParameters):
            return NotImplemented
        # Arrays have fixed shapes and dtype, so byte equality is exact value equality (up to -0.0 vs 0.0).
        return all(np.array_equal(getattr(self, n), getattr(other, n)) if n in _ARRAY_FIELDS
                   else getattr(self, n) == getattr(other, n) for n in _FIELDS)

    def __hash__(self):
        # Normalise -0.0 to 0.0 so that equal objects hash equally.
        return hash(tuple((np.asarray(getattr(self, n)) + 0.0).tobytes() if n in _ARRAY_FIELDS
                          else getattr(self, n) for n in _FIELDS))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def semi_regular(cls, r_b, r_t, gamma_b, gamma_t, **other_fields):
        """Parameters with semi-regular hexagonal base and platform (conventions §1).

        Parameters
        ----------
        r_b, r_t : float
            Base and platform circumradii (m).
        gamma_b, gamma_t : float
            Half-angles subtended by a base / platform vertex pair (rad).
        **other_fields
            Every other field of :class:`SRSPMParameters` (masses, inertias, ...).

        Returns
        -------
        SRSPMParameters
        """
        for key in ("base_points", "platform_points"):
            if key in other_fields:
                raise ParameterError(f"semi_regular builds {key} itself; do not pass it")
        return cls(base_points=semi_regular_vertices(r_b, gamma_b),
                   platform_points=semi_regular_vertices(r_t, gamma_t), **other_fields)

    @classmethod
    def thesis(cls, reading="companion", gravity=9.8):
        """The thesis SRSPM (Table A.1 geometry), in one of several readings of its mass data.

        Leg masses and inertias are computed from the tube formulas of conventions §2
        (solid rod of radius ``r_i = 0.0175`` and length 1.5 m; tube ``r_o = 0.02``, ``r_i``, length 0.5 m),
        the COM offsets are half the body lengths (0.75 m below ``a_i`` and 0.25 m above ``b_i``).

        Parameters
        ----------
        reading : {"companion", "table-labels", "steel-plate", "consistent-plate"}
            ``"companion"``
                What the companion code uses (all notebooks but [C1]/[C11]): steel ``rho = 7858``,
                ``m_a = 11.34042`` kg, ``m_b = 1.157186`` kg, and the hard-coded "CAD" platform
                ``m_p = 0.20339`` kg, ``I_p = diag(1.17172, 1.17172, 2.343101)`` kg m^2. Note that this
                platform inertia is far too large for its mass (conventions §8 item 3).
            ``"table-labels"``
                Thesis Table A.1 taken literally (conventions §8 item 2): the table pairs 11.3404 kg with
                the 0.5 m body and 1.15719 kg with the 1.5 m body, i.e. the two leg masses are swapped
                relative to the companion reading. Inertias, lengths and COM offsets are kept (they match
                the companion labels to the table's rounding).
            ``"steel-plate"``
                The [C1]/[C11] reading (conventions §8 items 3-4): ``rho = 8050`` for the legs and a steel
                plate of thickness 0.01 m with ``m_p = rho t (3 sqrt 3 / 2) r_t^2 = 70.4292`` kg and
                ``I_zz = m_p r_t^2 (1 - 2/3 sin^2(pi/6)) = 19.7641``, ``I_xx = I_yy = I_zz / 2``. This keeps
                the notebooks' formula, which is twice the regular-hexagon value (§8 item 4).
            ``"consistent-plate"``
                Companion legs and ``m_p = 0.20339`` kg, with an inertia consistent with that mass
                (conventions §8 items 3-4): a thin regular-hexagon plate of circumradius ``r_t``,
                ``I_zz = 5/12 m_p r_t^2``, ``I_xx = I_yy = I_zz / 2``.
        gravity : float, default 9.8
            Gravitational acceleration (m/s^2). 9.8 is the companion code's value; the thesis gives
            none (conventions §8 item 5).

        Returns
        -------
        SRSPMParameters
            With ``stroke=None``.
        """
        geometry = _THESIS_GEOMETRY
        rho = _STEEL_RHO_C1 if reading == "steel-plate" else _STEEL_RHO
        m_a, i_a = solid_cylinder(rho, _R_INNER, _L_ROD)
        m_b, i_b = tube(rho, _R_OUTER, _R_INNER, _L_CYL)
        r_t = geometry["r_t"]
        if reading == "companion":
            m_p, i_p = CAD_PLATFORM_MASS, np.diag(CAD_PLATFORM_INERTIA)
        elif reading == "table-labels":
            m_a, m_b = m_b, m_a
            m_p, i_p = CAD_PLATFORM_MASS, np.diag(CAD_PLATFORM_INERTIA)
        elif reading == "steel-plate":
            m_p = rho * _PLATE_THICKNESS * 1.5 * np.sqrt(3.0) * r_t**2
            izz = m_p * r_t**2 * (1.0 - 2.0 / 3.0 * np.sin(np.pi / 6.0) ** 2)
            i_p = np.diag([izz / 2.0, izz / 2.0, izz])
        elif reading == "consistent-plate":
            m_p = CAD_PLATFORM_MASS
            izz = 5.0 / 12.0 * m_p * r_t**2
            i_p = np.diag([izz / 2.0, izz / 2.0, izz])
        else:
            raise ParameterError(
                "reading must be one of 'companion', 'table-labels', 'steel-plate', 'consistent-plate', "
                f"got {reading!r}")
        return cls.semi_regular(
            **geometry,
            rod_mass=m_a, rod_inertia=i_a, rod_com=_L_ROD / 2.0, rod_length=_L_ROD,
            cylinder_mass=m_b, cylinder_inertia=i_b, cylinder_com=_L_CYL / 2.0, cylinder_length=_L_CYL,
            platform_mass=m_p, platform_inertia=i_p, gravity=gravity, stroke=None)

    # ------------------------------------------------------------------ copies and serialisation
    def replace(self, **changes):
        """A new, validated object with some fields changed (``dataclasses.replace``).

        Raises
        ------
        ParameterError
            For an unknown field name or an invalid new value.
        """
        unknown = sorted(set(changes) - set(_FIELDS))
        if unknown:
            raise ParameterError(f"unknown SRSPMParameters field(s) {unknown}; fields are {list(_FIELDS)}")
        return dataclasses.replace(self, **changes)

    def as_dict(self):
        """Every field by name: writable array copies, floats, and ``stroke`` as a tuple or None."""
        return {n: (getattr(self, n).copy() if n in _ARRAY_FIELDS else getattr(self, n)) for n in _FIELDS}

    def to_json(self, path=None):
        """Serialise to JSON (floats at repr precision, so the round trip is exact).

        Parameters
        ----------
        path : str or os.PathLike, optional
            If given, the text is also written to this file.

        Returns
        -------
        str
            The JSON text, tagged ``"format": "pmdyn.srspm-parameters/1"`` with a ``"units"`` table.
        """
        return serial.to_json(self, FORMAT_TAG, _UNITS, path, fields=_FIELDS)

    @classmethod
    def from_json(cls, source):
        """Read parameters written by :meth:`to_json`.

        Parameters
        ----------
        source : str or os.PathLike
            JSON text (a string whose first non-blank character is ``{``) or a file path.

        Returns
        -------
        SRSPMParameters

        Raises
        ------
        ParameterError
            Malformed JSON, wrong ``format`` tag, unknown or missing keys, or invalid values.
        """
        return serial.from_json(cls, source, FORMAT_TAG, what="SRSPM parameter JSON", fields=_FIELDS)
