"""Peer engines (optional extras, ``pip install -e '.[peers]'``) for cross-validation and benchmarks.

* :mod:`pmdyn.peers.pinocchio_srspm`: the SRSPM as a closed-loop Pinocchio model (``pin`` on PyPI).
* :mod:`pmdyn.peers.mujoco_srspm`: the SRSPM in MuJoCo, loops closed by soft ``connect`` equalities.
* :mod:`pmdyn.peers.pinocchio_six_rss`: the 6-RSS as a closed-loop Pinocchio model (world-axes couplers).
* :mod:`pmdyn.peers.pinocchio_three_rpr`: the planar 3-RPR as a closed-loop Pinocchio model.
* :mod:`pmdyn.peers.common`: what they share (the optional import and its guard, the fixed-step RK4 run of
  the Pinocchio peers and its :class:`~pmdyn.peers.common.RK4Result`).
"""
