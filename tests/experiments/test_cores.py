"""The compiled cores' warm-up: after it, numba's cache holds every entry point."""

from experiments import cores


def test_after_the_warm_up_every_entry_point_is_in_the_cache():
    cores.warm()  # the session did it already; a second one loads from the cache
    assert cores.cached()
    assert cores.warm() < cores.SLOW_S  # nothing left to compile
