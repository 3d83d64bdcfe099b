"""What the process uses, for the soak and memory benchmarks and the viewer's soak samples."""

from __future__ import annotations


def rss_mb() -> float:
    """Resident memory of this process in MB (from /proc; NaN where there is none)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")
