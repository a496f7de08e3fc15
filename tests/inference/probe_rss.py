"""Peak memory of a probe subprocess (shared by memory_probe.py and selection_probe.py)."""

from __future__ import annotations


def peak_rss_mb() -> float:
    """This process's own peak RSS (``VmHWM`` of /proc/self/status, MiB). Not ``resource.getrusage``:
    on Linux its ``ru_maxrss`` survives ``execve`` and so starts at the parent's peak (the pytest
    process, over 1 GB in a full run) for every subprocess; VmHWM belongs to the new image only."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
