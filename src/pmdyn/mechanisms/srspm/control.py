"""The thesis's closed-loop settings for the SRSPM (Ch. 7; the conditions of the tracking experiments).

:data:`NOMINAL_PEAK` is a recorded value of a computation that anyone can repeat
(:func:`pmdyn.control.loop.nominal_peak` of the SRSPM; a test checks that the two agree), and
:data:`FORCE_LIMIT` is the rule of :func:`pmdyn.control.loop.default_force_limit` applied to it; the
specification's ``input_limit`` is :data:`FORCE_LIMIT`.

Examples
--------
>>> from pmdyn.mechanisms.srspm.control import CONDITIONS, FORCE_LIMIT
>>> round(FORCE_LIMIT, 1), sorted(CONDITIONS)
(5583.6, ['ideal', 'realistic'])
"""

#: N: the peak |leg force| of nominal actuator-space computed torque on the 4 s square (the companion code's
#: rectangle, 1 s per side) in the sampled loop at 1 kHz with an exact plant, no delay, noise or limit,
#: rounded to 0.01 N
NOMINAL_PEAK = 4652.99
#: N: the default leg-force limit, 1.2 x :data:`NOMINAL_PEAK`, so that the 2 s square saturates
FORCE_LIMIT = 1.2 * NOMINAL_PEAK

#: the two conditions of the closed-loop experiments: an ideal loop, and a realistic one (one sample of delay,
#: 10 um of leg-encoder noise, a plant with the table-labels reading of the legs' masses, a heavier platform
#: and a 3 kg payload)
CONDITIONS = {
    "ideal": {"rate": 1000.0, "delay": 0, "noise": 0.0, "seed": 0, "force_limit": FORCE_LIMIT, "plant": None},
    "realistic": {"rate": 1000.0, "delay": 1, "noise": 1e-5, "seed": 0, "force_limit": FORCE_LIMIT,
                  "plant": {"reading": "table-labels", "platform_mass_scale": 1.2, "payload": 3.0}},
}

__all__ = ["NOMINAL_PEAK", "FORCE_LIMIT", "CONDITIONS"]
