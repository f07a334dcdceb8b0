"""A drillmc plugin (tests/test_plugins.py): ``demo_coulomb``, ``demo_speed``, ``demo_bit`` and
``demo_lag``, drillmc's ``coulomb`` law, ``speed`` top, ``bit`` reading and ``lag`` instrument
under other names, and ``demo_lagged_pi``, a top of three states, found by the entry points of its
``pyproject.toml``."""
