"""Domain leases: exclusive, and a domain just released is not handed out again at once."""

from __future__ import annotations

from ductbot_bringup.graph.processes import DomainLease


def test_consecutive_leases_of_one_process_take_different_domains() -> None:
    seen = []
    for _ in range(5):
        lease = DomainLease()
        seen.append(lease.domain_id)
        lease.release()
    assert len(set(seen)) == 5, seen


def test_a_held_domain_is_not_leased_twice() -> None:
    held = [DomainLease() for _ in range(3)]
    try:
        assert len({lease.domain_id for lease in held}) == 3
    finally:
        for lease in held:
            lease.release()
