"""pmdyn: Lagrangian dynamics of parallel manipulators (the executable edition of Sathuluri, 2019).

Layers (imports flow one way, top to bottom):

* ``pmdyn.description``   -- how a mechanism is described (bodies, coordinates, constraints, parameters)
* ``pmdyn.mechanisms``    -- concrete mechanisms written in that language (pendulum, four-bar, SRSPM, ...)
* ``pmdyn.symbolic``      -- the Lagrangian engine: M(q), h(q, qdot), G(q), constraint Jacobian and bias
* ``pmdyn.codegen``       -- one jointly CSE'd kernel per model, compiled C or a pure-numpy fallback, cached on disk
* ``pmdyn.kinematics``    -- closed-form and iterative kinematics (IK, FK, root tracking)
* ``pmdyn.formulations``  -- constrained forward dynamics and the mappings to independent coordinates
* ``pmdyn.simulation``    -- integrators, the ``simulate`` API and the consistency checks e1-e4
* ``pmdyn.viz``           -- meshcat scenes and static HTML export

Citations of the form "conventions §x" or "conventions §x item y" in the docstrings and tests refer to the
book's Appendix D (book/d-conventions.md), which restates the conventions of the thesis's companion code and
its differences from the thesis text.
"""

__version__ = "0.1.0"



def simulate(*args, **kwargs):
    """Simulate the SRSPM; see :func:`pmdyn.simulation.simulate.simulate`."""
    from .simulation.simulate import simulate as _simulate

    return _simulate(*args, **kwargs)
