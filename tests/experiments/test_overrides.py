"""Named settings changed from the command line: typed, checked by their own classes."""

import pytest

from experiments import overrides
from world.swarm import SwarmSettings


def test_a_nested_setting_is_set_with_its_fields_type():
    changed = overrides.apply(SwarmSettings(), {"robot.p_min": "1e-3", "robot.refractory": "150",
                                                "arena.n_obstacles": 12.0, "stop_rule": "each"})
    assert changed.robot.p_min == 1e-3 and changed.robot.refractory == 150 and changed.arena.n_obstacles == 12
    assert changed.stop_rule == "each" and changed.arena.width == SwarmSettings().arena.width


@pytest.mark.parametrize(("changes", "says"), [
    ({"robot.pmin": "1"}, "unknown setting 'robot.pmin'"),
    ({"robot": "1"}, "is a group"),
    ({"robot.refractory": "1.5"}, "is not int"),
    ({"robot.k": "steep"}, "is not float"),
    ({"stop_rule": "sometimes"}, "stop rule 'sometimes'"),
    ({"dead_mode": "ghost"}, "dead mode 'ghost'"),
])
def test_a_bad_setting_is_refused_in_one_line_naming_it(changes, says):
    with pytest.raises(ValueError, match=says) as err:
        overrides.apply(SwarmSettings(), changes)
    assert "\n" not in str(err.value)


def test_the_text_of_a_setting_is_split_into_its_values():
    assert overrides.split("robot.k=1, 2,4") == ("robot.k", ["1", "2", "4"])
    with pytest.raises(ValueError, match="expected PATH=VALUE"):
        overrides.split("robot.k")
    assert "robot.p_min" in overrides.paths(SwarmSettings()) and "arena.width" in overrides.paths(SwarmSettings())
