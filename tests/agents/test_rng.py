"""The counter-based draws' purposes: one counter value each."""

from evomas.agents.rng import Purpose


def test_every_purpose_has_a_counter_of_its_own():
    # an IntEnum silently turns a repeated value into an alias of the first name
    assert len(Purpose.__members__) == len(Purpose) == len({p.value for p in Purpose})
