"""``python -m sim_bridge.experiment``: the same as ``cross experiment``."""

from sim_bridge.experiment.cli import main

raise SystemExit(main())
