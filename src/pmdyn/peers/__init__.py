"""Peer engines (optional extras, ``pip install -e '.[peers]'``) for cross-validation and benchmarks.

* :mod:`pmdyn.mechanisms.srspm.pinocchio`: the SRSPM as a closed-loop Pinocchio model (``pin`` on PyPI).
* :mod:`pmdyn.mechanisms.srspm.mujoco`: the SRSPM in MuJoCo, loops closed by soft ``connect`` equalities.
* :mod:`pmdyn.mechanisms.six_rss.pinocchio`: the 6-RSS as a closed-loop Pinocchio model (couplers on spherical joints).
* :mod:`pmdyn.mechanisms.three_rpr.pinocchio`: the planar 3-RPR as a closed-loop Pinocchio model.
* :mod:`pmdyn.peers.common`: what they share (the optional import and its guard, the fixed-step RK4 run of
  the Pinocchio peers and its :class:`~pmdyn.peers.common.RK4Result`).
"""
