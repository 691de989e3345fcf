"""The recorder's per-topic accounting from publisher sequence numbers."""

from __future__ import annotations

from ductbot_bringup.bags.writer import TopicStats


def stats_of(sequences: list[int | None], publishers: int = 1) -> TopicStats:
    stats = TopicStats()
    stats.note_publishers(publishers)
    for sequence in sequences:
        stats.account(sequence)
    return stats


def test_a_gap_in_a_single_publishers_sequence_counts_as_loss() -> None:
    stats = stats_of([1, 2, 3, 6, 7, 9])
    assert (stats.received, stats.lost, stats.before_first, stats.measured) == (6, 3, 0, True)


def test_the_first_sequence_number_says_what_was_published_before_recording() -> None:
    stats = stats_of([41, 42, 43])
    assert (stats.received, stats.lost, stats.before_first) == (3, 0, 40)


def test_several_publishers_seen_at_any_time_make_the_topic_unmeasured() -> None:
    stats = stats_of([7, 1, 9, 2])
    assert stats.measured  # one publisher noted so far
    stats.note_publishers(2)
    stats.note_publishers(1)  # the most ever seen counts
    assert not stats.measured and stats.received == 4


def test_messages_without_sequence_numbers_are_counted_but_unmeasured() -> None:
    stats = stats_of([None])
    assert (stats.received, stats.measured) == (1, False)


def test_a_split_part_continues_the_sequence() -> None:
    first = stats_of([5, 6, 8])
    part = first.continued()
    for sequence in (9, 11):
        part.account(sequence)
    assert (part.received, part.lost, part.before_first, part.measured) == (2, 1, 4, True)
