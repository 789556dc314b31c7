"""Peer engines (optional extras, ``pip install -e '.[peers]'``) for cross-validation and benchmarks.

* :mod:`pmdyn.peers.pinocchio_srspm`: the SRSPM as a closed-loop Pinocchio model (``pin`` on PyPI).
* :mod:`pmdyn.peers.mujoco_srspm`: the SRSPM in MuJoCo, loops closed by soft ``connect`` equalities.
"""
