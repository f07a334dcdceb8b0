"""Independent implementations drillmc is checked and raced against (not part of the package).

- :mod:`kernels.reference`: event-driven ``scipy.integrate.solve_ivp`` (DOP853), one sample at
  a time, exact stick phases: the accuracy yardstick.
- :mod:`kernels.chain`: the same for strings of N inertias (docs/spec.md sections 7 and 8: a
  prescribed, torque-driven or PI-driven top, the bit-rock laws), stick at the bit, the PI's
  clip as events.
- :mod:`kernels.naive`: the literal port (Karnopp's law in every RK4 stage), vectorised with
  NumPy: what a first implementation gets wrong.
"""
