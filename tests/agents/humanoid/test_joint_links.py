"""The joints' lossy and slow links, without any network."""

from evomas.agents.humanoid.joint_links import LinkFaults

LINK = ("joint_up", 3)


def test_a_delayed_message_serves_the_tick_d_later_and_tick_0_serves_the_first_ones():
    links = LinkFaults(agent=1, delay=2)
    assert links.serves(0) == [2, 0, 1] and links.serves(5) == [7]
    assert LinkFaults(agent=1).serves(5) == [5]


def test_losses_are_keyed_never_the_first_message_and_about_their_rate():
    links, other = LinkFaults(agent=1, loss=0.3, seed=4), LinkFaults(agent=1, loss=0.3, seed=4)
    assert not links.lost(LINK, 0)  # nothing heard yet: nothing to fall back on
    links.hear(LINK, 0, "v0")
    other.hear(LINK, 0, "v0")
    draws = [links.lost(LINK, t) for t in range(1, 2001)]
    assert draws == [other.lost(LINK, t) for t in range(1, 2001)]
    assert 0.25 < sum(draws) / len(draws) < 0.35
    assert draws != [LinkFaults(agent=2, loss=0.3, seed=4, heard=dict(links.heard)).lost(LINK, t)
                     for t in range(1, 2001)]  # each receiver draws its own


def test_the_fallback_is_the_last_value_before_the_lost_one_even_after_later_ones_came():
    """With a delay a receiver may hear ticks 7 and 8 before its wait for a lost tick 6 is
    over; three losses in a row (4, 5, 6) must still find tick 3, never a later value."""
    links = LinkFaults(agent=1, loss=0.1, delay=1, keep=4)
    for t in (0, 1, 2, 3, 7, 8):
        links.hear(LINK, t, f"v{t}")
    assert links.before(LINK, 6) == (3, "v3") and links.before(LINK, 8) == (7, "v7")
    for t in range(9, 30):
        links.hear(LINK, t, f"v{t}")
    assert links.before(LINK, 6) is None and links.oldest(LINK)[0] > 6  # too many losses: beyond what is kept
