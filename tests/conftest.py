"""Settings for the whole suite."""

import os
import sys

from cross.config import NUMERIC_ENV

# The seeded trials the tests play in process must compute as the launched children do (NumPy
# reads this when it is first imported, so nothing may have imported it yet).
assert "numpy" not in sys.modules, "numpy was imported before tests/conftest.py could hold its instruction set"
for _name, _value in NUMERIC_ENV.items():
    os.environ.setdefault(_name, _value)

from hypothesis import HealthCheck, settings  # noqa: E402

# Property tests check algebra, not speed: on a shared 2-core machine (CI runs the suite on both
# cores) a slow example must not fail a correct test.
settings.register_profile("cross", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("cross")
