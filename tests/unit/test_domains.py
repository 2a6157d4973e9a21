"""A ROS domain of its own per run: the port blocks, the sockets found, the locks held."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from grasp_runtime import domains
from grasp_runtime.domains import (
    bound_udp_ports,
    claim_domain,
    domain_in_use,
    domain_ports,
    isolate,
)


def test_each_domain_has_its_block_of_rtps_ports() -> None:
    assert domain_ports(0) == range(7400, 7650)
    assert domain_ports(1).start == 7650  # discovery multicast of domain 1, as Fast DDS binds
    assert domain_ports(100).stop <= 32768  # below Linux's ephemeral ports
    assert list(domains.DOMAINS) == list(range(1, 101))


def test_the_kernel_tables_are_read(tmp_path: Path) -> None:
    table = tmp_path / "udp"
    table.write_text(
        "  sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid\n"
        "  12: 0100007F:1CF2 00000000:0000 07 00000000:00000000 00:00000000 00000000     0\n"
        "  13: 00000000:1DEC 00000000:0000 07 00000000:00000000 00:00000000 00000000     0\n"
    )
    assert bound_udp_ports([str(table), str(tmp_path / "missing")]) == {0x1CF2, 0x1DEC}


def _bind_in(domain: int) -> socket.socket:
    """A UDP socket on loopback in ``domain``'s block, as a participant there would hold."""
    for port in reversed(domain_ports(domain)):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(("127.0.0.1", port))
            return sock
        except OSError:
            sock.close()
    pytest.skip(f"no port of domain {domain}'s block is free to bind")


def test_a_domain_with_a_participant_here_is_skipped(tmp_path: Path) -> None:
    free = [d for d in domains.DOMAINS if not domain_in_use(d)][:2]
    sock = _bind_in(free[0])
    try:
        assert domain_in_use(free[0])
        with claim_domain(free, directory=tmp_path) as lease:
            assert lease.domain == free[1]
    finally:
        sock.close()


def test_a_domain_another_run_holds_is_skipped_until_it_is_released(tmp_path: Path) -> None:
    free = [d for d in domains.DOMAINS if not domain_in_use(d)][:2]
    first = claim_domain(free, directory=tmp_path)
    second = claim_domain(free, directory=tmp_path)  # a lock is per open file: this one waits
    assert (first.domain, second.domain) == tuple(free)
    with pytest.raises(RuntimeError, match="no free ROS domain"):
        claim_domain(free, directory=tmp_path)
    first.release()
    with claim_domain(free, directory=tmp_path) as third:
        assert third.domain == free[0]
    second.release()


def test_a_given_domain_is_kept_and_an_unset_one_is_claimed(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(domains.LOCK_DIR_ENV, str(tmp_path / "locks"))
    assert isolate({"ROS_DOMAIN_ID": "0"}) == (0, None)  # shared on purpose, even domain 0
    environ: dict[str, str] = {}
    domain, lease = isolate(environ)
    assert lease is not None and lease.domain == domain and environ["ROS_DOMAIN_ID"] == str(domain)
    assert domain in domains.DOMAINS
    assert (tmp_path / "locks" / f"domain-{domain}.lock").exists()
    lease.release()
    with pytest.raises(ValueError, match="whole number"):
        isolate({"ROS_DOMAIN_ID": "seven"})
