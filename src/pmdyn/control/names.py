"""The names of the closed-loop studies' references and controllers (:mod:`pmdyn.control.study`), importable
without the control modules (the command line lists them in its help)."""

REFERENCES = ("circle", "lissajous", "square4", "square2")
CONTROLLERS = ("ctc", "osc", "mpc")
