"""Private ROS domain IDs for concurrent runs on one machine.

A domain is reserved by an exclusive lock on a file in the temp folder, held for
the life of the process (or until ``release``), so test processes, pytest-xdist
workers and parallel campaign runs never share a DDS domain.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import IO

_held: dict[int, IO] = {}


def reserve_domain_id(first: int = 1, last: int = 100) -> int:
    """Take the first free ROS domain in ``first..last`` (non-blocking file lock)."""
    folder = Path(os.environ.get("TMPDIR", "/tmp"))
    for domain_id in range(first, last + 1):
        if domain_id in _held:
            continue
        handle = open(folder / f"roller_rig_ros_domain_{domain_id}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held[domain_id] = handle
        return domain_id
    raise RuntimeError(f"no free ROS domain ID in {first}..{last}")


def release_domain_id(domain_id: int) -> None:
    handle = _held.pop(domain_id, None)
    if handle is not None:
        handle.close()
