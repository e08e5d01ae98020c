"""The compiled cores' warm-up: after it, numba's cache holds every entry point."""

from experiments import cores


def test_after_the_warm_up_every_entry_point_is_in_the_cache():
    cores.warm()  # the session did it already; a second one loads from the cache
    assert cores.cached()
    assert cores.warm() < 5.0  # nothing left to compile (a cold compile takes about 14 s; 0.2-0.6 s cached)
