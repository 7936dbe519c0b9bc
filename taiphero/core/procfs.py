"""Memory figures and the processor's name from Linux's /proc files."""

from __future__ import annotations

import functools


def kib_field(path: str, key: str) -> int | None:
    """Bytes of the "key:  N kB" line of a /proc file (MemAvailable of /proc/meminfo,
    VmHWM of /proc/self/status), or None where the file or the line is missing."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


@functools.cache  # a process runs on one processor: read it once, not per run folder
def cpu_model() -> str:
    """The processor's name ("model name" of /proc/cpuinfo, e.g. "AMD EPYC"); elsewhere
    what the platform module says, or "unknown"."""
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and value.strip():
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"
