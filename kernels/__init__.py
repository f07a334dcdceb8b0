"""Independent implementations drillmc is checked and raced against (not part of the package).

- :mod:`kernels.reference`: event-driven ``scipy.integrate.solve_ivp`` (DOP853), one sample at
  a time, exact stick phases: the accuracy yardstick.
- :mod:`kernels.naive`: the literal port (Karnopp's law in every RK4 stage), vectorised with
  NumPy: what a first implementation gets wrong.
"""
