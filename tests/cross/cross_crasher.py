"""A process that dies on purpose after ``CRASH_AFTER_S`` seconds (default 0.1), with code 3."""

import os
import sys
import time

time.sleep(float(os.environ.get("CRASH_AFTER_S", "0.1")))
sys.exit(3)
