"""The PyBullet backend: a kid-size humanoid soccer world, its sensors and referee, trials, and
the bridge process that serves them to the roles over zenoh (see the README, "The simulator").

Only this package imports PyBullet. Entry points: ``python -m sim_bridge.bridge`` (the process),
``python -m sim_bridge bench|replay``, and :class:`sim_bridge.trial.Trial` in Python.
"""
