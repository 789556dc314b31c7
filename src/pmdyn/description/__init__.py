"""pmdyn.description: the language in which mechanisms are written (bodies, coordinates, constraints)."""

from .mechanism import (Body, Mechanism, indexed_symbols, inertia_symbols, inertia_values, platform_frame,
                        point_symbols)
from .rotations import cayley, rot_x, rot_y, rot_z, skew, vee

__all__ = ["Body", "Mechanism", "indexed_symbols", "inertia_symbols", "inertia_values", "platform_frame", "point_symbols", "cayley", "rot_x",
           "rot_y", "rot_z", "skew", "vee"]
