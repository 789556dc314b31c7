"""pmdyn.kinematics: closed-form and iterative kinematics that any mechanism uses (rotations, root tracking,
homotopy continuation); a mechanism's own kinematics live in its package (e.g. :mod:`pmdyn.mechanisms.srspm.fk`)."""
