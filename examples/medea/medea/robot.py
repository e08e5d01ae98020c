"""A mEDEA robot process."""

import evomas

from medea.rule import MEDEA


class MedeaRobot(evomas.RuleActor):
    rule = MEDEA


if __name__ == "__main__":
    evomas.run_actor(MedeaRobot, evomas.parse_context())
