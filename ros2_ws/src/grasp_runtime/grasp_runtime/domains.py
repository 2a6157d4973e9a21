"""A ROS domain of its own for each run on a machine, so that two runs never meet.

Every participant of ROS domain ``d`` (Fast DDS, and any RTPS implementation) binds UDP ports
in the domain's block, ``7400 + 250 d`` up to 249 above it (discovery and user traffic, unicast
and multicast; its shared-memory segments are named after the same ports). A domain with no UDP
socket of this machine in its block has no participant here. Two runs that start at the same
moment could both see a block empty before either has opened a socket, so a run also holds an
advisory lock on the domain (a file lock in a directory every user may write to) for as long as
it lives; the kernel drops the lock when the process ends, however it ends.

Only domains 1-100 are handed out: 0 is where every ROS program without a ``ROS_DOMAIN_ID``
goes, and above 100 the blocks reach Linux's ephemeral ports (32768 and up), where any
program's outgoing sockets may sit.

Why not ROS's own ``domain_coordinator`` (``ros-jazzy-domain-coordinator`` 0.12.0, what
launch_testing uses): it claims domain ``d`` by binding TCP port 32768 + ``d`` on every
interface (``''``), where this project binds nothing beyond loopback; it never looks whether a
domain already has participants on the machine (a user's own ROS program on domain 3 gets a
run's traffic beside it), which the port check here does; and an ``OSError`` raised inside its
``with`` block is taken for a busy port and retried, ending in "generator didn't stop after
throw()" (tried: version 0.12.0 on Python 3.11) instead of the error itself.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

PORT_BASE = 7400
"""The RTPS port of domain 0's discovery (the specification's PB)."""
DOMAIN_GAIN = 250
"""Ports between consecutive domains' blocks (the specification's DG)."""
DOMAINS = range(1, 101)
"""The domains :func:`claim_domain` hands out."""
LOCK_DIR_ENV = "GRASP_DOMAIN_LOCK_DIR"
"""Environment variable naming the directory of the domain locks (default: a shared one in the
system's temporary directory)."""


def domain_ports(domain: int) -> range:
    """The UDP ports a participant of ``domain`` may bind."""
    start = PORT_BASE + DOMAIN_GAIN * domain
    return range(start, start + DOMAIN_GAIN)


def bound_udp_ports(tables: Iterable[str] = ("/proc/net/udp", "/proc/net/udp6")) -> set[int]:
    """The local ports of every UDP socket of this machine (network namespace), any address.

    Args:
        tables: Kernel socket tables to read (lines ``sl local_address:port ...``, hex).
    """
    ports: set[int] = set()
    for table in tables:
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if len(fields) > 1 and ":" in fields[1]:
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


def domain_in_use(domain: int, ports: set[int] | None = None) -> bool:
    """Whether a socket of this machine sits in ``domain``'s port block (a participant is on it).

    Args:
        domain: The ROS domain id.
        ports: The bound UDP ports (:func:`bound_udp_ports` when omitted).
    """
    block = domain_ports(domain)
    return any(port in block for port in (bound_udp_ports() if ports is None else ports))


class DomainLease:
    """A domain held for this process: no other :func:`claim_domain` hands it out meanwhile.

    Args:
        domain: The domain id.
        fd: The open lock file, locked; closing it releases the domain.
    """

    def __init__(self, domain: int, fd: int) -> None:
        self.domain = domain
        self._fd: int | None = fd

    def release(self) -> None:
        """Gives the domain back (it is also given back when the process ends)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"DomainLease(domain={self.domain}, held={self._fd is not None})"


def lock_dir() -> Path:
    """The directory of the domain locks, created (writable by every user) if missing."""
    directory = Path(
        os.environ.get(LOCK_DIR_ENV) or Path(tempfile.gettempdir()) / "grasp-ros-domains"
    )
    if not directory.is_dir():
        directory.mkdir(parents=True, exist_ok=True)
        # Like /tmp: every user's runs lock here, and none can remove another's lock file.
        with contextlib.suppress(OSError):
            directory.chmod(0o1777)
    return directory


def _try_lock(directory: Path, domain: int) -> int | None:
    """The locked lock file of ``domain``, or ``None`` if another process holds it."""
    path = directory / f"domain-{domain}.lock"
    fd = os.open(path, os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as error:
        os.close(fd)
        if error.errno in (errno.EWOULDBLOCK, errno.EACCES):
            return None
        raise
    return fd


def claim_domain(candidates: Iterable[int] = DOMAINS, directory: Path | None = None) -> DomainLease:
    """Claims the first domain of ``candidates`` that no participant on this machine uses and no
    other run holds.

    Raises:
        RuntimeError: If every candidate is taken.
    """
    directory = lock_dir() if directory is None else directory
    for domain in candidates:
        if domain_in_use(domain):
            continue
        fd = _try_lock(directory, domain)
        if fd is None:
            continue
        # Sockets opened between the first look and the lock belong to a run that holds no lock
        # (a user's own ROS program): look again now that no claimant can race us.
        if domain_in_use(domain):
            os.close(fd)
            continue
        return DomainLease(domain, fd)
    raise RuntimeError(
        "no free ROS domain on this machine (every one of 1-100 has participants or is held "
        "by another run); set ROS_DOMAIN_ID to share one on purpose"
    )


def isolate(environ: dict[str, str] | None = None) -> tuple[int, DomainLease | None]:
    """Gives this process (and what it starts) a domain of its own unless one is set.

    A ``ROS_DOMAIN_ID`` already in ``environ`` is kept (the user chose to share it); otherwise a
    free domain is claimed and written there.

    Args:
        environ: The environment to read and update (``os.environ`` when omitted).

    Returns:
        The domain id, and the lease to keep for as long as the run lives (``None`` when the
        domain was given).

    Raises:
        ValueError: If the given ``ROS_DOMAIN_ID`` is not a number.
        RuntimeError: If no domain is free.
    """
    environ = os.environ if environ is None else environ
    given = environ.get("ROS_DOMAIN_ID", "").strip()
    if given:
        if not given.isdigit():
            raise ValueError(f"ROS_DOMAIN_ID must be a whole number >= 0, got {given!r}")
        return int(given), None
    lease = claim_domain()
    environ["ROS_DOMAIN_ID"] = str(lease.domain)
    return lease.domain, lease
