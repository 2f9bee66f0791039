"""How busy the machine's cores are, second by second, while a command runs (from /proc/stat):
where a grid leaves a core idle (start-ups, stops, the last launch alone).

    .venv/bin/python tests/processes/busy_cores.py COMMAND [ARGS ...]

prints the busy cores of each second, then the wall time and the mean.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time


def _jiffies() -> tuple[int, int]:
    """(all, idle and iowait) jiffies of the machine so far."""
    fields = [int(f) for f in open("/proc/stat").readline().split()[1:]]
    return sum(fields), fields[3] + fields[4]


def main(command: list[str]) -> None:
    cores = os.cpu_count() or 1
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    started, last, busy = time.monotonic(), _jiffies(), []
    while proc.poll() is None:
        time.sleep(1.0)
        now = _jiffies()
        total, idle = now[0] - last[0], now[1] - last[1]
        last = now
        busy.append(round(cores * (1 - idle / max(total, 1)), 2))
    print(" ".join(map(str, busy)), f"| wall {time.monotonic() - started:.1f} s, mean busy cores "
          f"{sum(busy) / max(len(busy), 1):.2f} of {cores}")


if __name__ == "__main__":
    main(sys.argv[1:])
