"""pmdyn.kinematics"""

from .srspm_fk import forward_kinematics

__all__ = ["forward_kinematics"]
