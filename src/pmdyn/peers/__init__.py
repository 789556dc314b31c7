"""Peer engines (optional extras, ``pip install -e '.[peers]'``) for cross-validation and benchmarks.

* :mod:`pmdyn.peers.pinocchio_srspm`: the SRSPM as a closed-loop Pinocchio model (``pin`` on PyPI).
* :mod:`pmdyn.peers.mujoco_srspm`: the SRSPM in MuJoCo, loops closed by soft ``connect`` equalities.
* :mod:`pmdyn.peers.pinocchio_six_rss`: the 6-RSS as a closed-loop Pinocchio model (world-axes couplers).
* :mod:`pmdyn.peers.pinocchio_three_rpr`: the planar 3-RPR as a closed-loop Pinocchio model.
"""
