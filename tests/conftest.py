"""Settings for the whole suite."""

from hypothesis import HealthCheck, settings

# Property tests check algebra, not speed: on a shared 2-core machine (CI runs the suite on both
# cores) a slow example must not fail a correct test.
settings.register_profile("cross", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("cross")
