"""mEDEA as an evomas experiment: ``evomas medea`` runs it on the chapter's arena and robots,
``evomas medea-compare`` draws it against the chapter's GA."""

import evomas

from medea import compare
from medea.rule import MEDEA, MedeaParams

ROBOTS = evomas.RuleProcess("medea.rule:MEDEA")


def _commands(sub) -> None:
    evomas.add_rule_command(sub, "medea", "mEDEA (Bredeche & Montanier): genomes spread by meeting, no fitness",
                            ROBOTS)
    compare.add_parser(sub)


EXPERIMENT = evomas.Experiment("medea", _commands)
__all__ = ["EXPERIMENT", "MEDEA", "MedeaParams"]
