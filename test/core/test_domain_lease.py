"""Domain leases: exclusive, a domain just released is not handed out again at once, and a
chosen domain is leased when free."""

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


def test_a_chosen_domain_is_leased_when_free_and_kept_off_automatic_leases() -> None:
    probe = DomainLease()  # a free domain to choose
    chosen_id = probe.domain_id
    probe.release()
    chosen = DomainLease.of(chosen_id)
    assert chosen is not None and chosen.domain_id == chosen_id
    others = []
    try:
        assert DomainLease.of(chosen_id) is None  # held: not taken twice
        while True:  # every other free domain of 1..101
            try:
                others.append(DomainLease())
            except RuntimeError:
                break
        assert others and chosen_id not in {lease.domain_id for lease in others}
    finally:
        chosen.release()
        for lease in others:
            lease.release()
    again = DomainLease.of(chosen_id)  # released: free again
    assert again is not None
    again.release()
