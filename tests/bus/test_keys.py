import pytest

from evomas.bus.keys import Keys, check_actor_name, check_run_id, user_of


def test_keys_live_under_the_run_prefix():
    keys = Keys("run-1")
    assert keys.sense("robot/3") == "evo/run-1/robot/3/sense"
    assert keys.act("joint/LARM_JOINT0") == "evo/run-1/joint/LARM_JOINT0/act"
    assert keys.area("robot/3") == "evo/run-1/robot/3/**"
    assert keys.all_leaves("robot", "act") == "evo/run-1/robot/*/act"
    assert keys.alive("world") == "evo/run-1/world/alive"


def test_name_of_inverts_the_leaves():
    keys = Keys("r")
    for leaf in (keys.sense, keys.act, keys.alive, keys.heartbeat):
        assert keys.name_of(leaf("robot/12")) == "robot/12"
    for wave in (keys.down, keys.up):
        assert keys.name_of(wave("joint/LLEG_JOINT0", "RLEG_JOINT0")) == "joint/LLEG_JOINT0"
    with pytest.raises(ValueError):
        keys.name_of("evo/other/robot/1/act")


@pytest.mark.parametrize("bad", ["", "a/b/c", "robot/*", "robot/**", "x y", "/robot", "robot/"])
def test_bad_actor_names_are_refused(bad):
    with pytest.raises(ValueError):
        check_actor_name(bad)


@pytest.mark.parametrize("bad", ["", "a/b", "*", "-x", "x" * 65])
def test_bad_run_ids_are_refused(bad):
    with pytest.raises(ValueError):
        check_run_id(bad)


def test_user_names():
    assert user_of("robot/3") == "robot-3"
    assert user_of("world") == "world"
