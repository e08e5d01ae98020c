"""Named settings changed from the command line: typed, checked by their own classes."""

import argparse
from dataclasses import dataclass, field

import pytest

from evomas.experiments import overrides
from evomas.world.swarm.swarm_world import SwarmSettings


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


@dataclass(frozen=True)
class Inner:
    depth: int = 3  # how deep, in levels


@dataclass(frozen=True)
class Knobs:
    """A rule's params: each field documented another way."""

    rate: float = 0.5  # per cycle
    name: str = "a"
    """the string under the field"""
    inner: Inner = field(default_factory=Inner)
    loud: bool = field(default=False, metadata={"help": "said in the metadata"})
    quiet: int = 1


def test_a_fields_help_is_its_metadata_its_comment_or_the_string_under_it():
    assert overrides.field_help(Knobs) == {"rate": "per cycle", "name": "the string under the field", "inner": "",
                                           "loud": "said in the metadata", "quiet": ""}


def test_each_leaf_of_a_params_class_is_an_option_stored_as_its_change():
    p = argparse.ArgumentParser(prog="evomas mine")
    p.add_argument("--set", dest="changes", action="append", default=[], type=overrides.setting)
    made = overrides.add_field_options(p, Knobs, "rule", "the rule")
    assert made == ["rule.rate", "rule.name", "rule.inner.depth", "rule.loud", "rule.quiet"]
    ns = p.parse_args(["--rate", "0.25", "--inner-depth", "5", "--loud", "--set", "rule.rate=0.125"])
    assert overrides.field_changes(ns, made) == [("rule.rate", 0.25), ("rule.name", "a"), ("rule.inner.depth", 5),
                                                 ("rule.loud", True), ("rule.quiet", 1), ("rule.rate", "0.125")]
    assert "how deep, in levels (default: 3)" in " ".join(p.format_help().split())
    with pytest.raises(SystemExit):
        p.parse_args(["--quiet", "1.5"])


def test_an_option_a_command_has_already_is_refused_naming_the_field():
    p = argparse.ArgumentParser(prog="evomas mine")
    p.add_argument("--rate")
    with pytest.raises(ValueError, match=r"Knobs.rate would be --rate, an option evomas mine has: rename it"):
        overrides.add_field_options(p, Knobs, "rule", "the rule")
