"""Message types of the swarm robots (their only language on the bus).

``robot_sense`` (world -> robot): the table 1 state, the encoders' forward distance of the
last cycle, and the IR messages delivered this tick (M of them, M <= MAX_INBOX); then each
observation its rule declares (:data:`evomas.agents.swarm.rule.OBSERVATIONS`, one optional field
each, declared there).
``robot_act`` (robot -> world): the table 2 action and the IR message to send (the world
stamps its sender from the key, which the router guarantees). Both take the IR message's
fields from its one declaration, :data:`evomas.agents.swarm.rule.MESSAGE`. ``robot_telemetry`` (robot ->
observer only): chromosome, fitness and event of the tick, for displays and the stop rule.
Every table code is range-checked by the codec: a message out of range is dropped and counted.
A robot may stand still (action ``STOPPED``) and have no genome (telemetry words -1): the
chapter's rule never does, other rules (:mod:`evomas.agents.swarm.rule`) may.
"""

from dataclasses import replace

from evomas.agents.swarm.rule import MESSAGE, OBSERVATIONS, STAMPED, column_spec
from evomas.agents.swarm.tables import N_WORDS, STOPPED, Action, Event, State
from evomas.bus.codec import Field, Schema, register

MAX_INBOX = 256
GENOME = Field("array", "int64", (N_WORDS,), lo=STOPPED, hi=int(max(Action)))  # a chromosome, or -1 words: none
INBOX_COLUMNS = tuple(f"in_{name}" for name in MESSAGE)
SENT = tuple(name for name in MESSAGE if name != STAMPED)  # what a robot's act carries of its message


def inbox_column(field: Field) -> Field:
    """The field of a column of up to MAX_INBOX delivered messages' ``field`` values."""
    dtype, tail = column_spec(field)
    return Field("array", dtype.name, (-1, *tail), MAX_INBOX, lo=field.lo, hi=field.hi)


SENSE = register(Schema("robot_sense", {
    "state": Field.code(State), "forward": Field("float"),
    **{f"in_{name}": inbox_column(carried.field) for name, carried in MESSAGE.items()},
    **{name: replace(seen.field, required=False) for name, seen in OBSERVATIONS.items()}}, same_length=INBOX_COLUMNS))
ACT = register(Schema("robot_act", {"action": Field("int", lo=STOPPED, hi=int(max(Action))),
                                    **{f"out_{name}": MESSAGE[name].field for name in SENT}}))
TELEMETRY = register(Schema("robot_telemetry", {
    "chrom": GENOME, "fitness": Field("float"), "crossovers": Field("int"),
    "mutations": Field("int"), "event": Field.code(Event), "partner": Field("int")}))
