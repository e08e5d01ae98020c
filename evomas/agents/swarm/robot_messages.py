"""Message types of the swarm robots (their only language on the bus).

``robot_sense`` (world -> robot): the table 1 state, the encoders' forward distance of the
last cycle, and the IR messages delivered this tick (M of them, M <= MAX_INBOX); then each
observation its rule declares (:data:`evomas.agents.swarm.rule.OBSERVATIONS`, one optional field
each, declared there).
``robot_act`` (robot -> world): the table 2 action and the IR message to send (the world
stamps its sender from the key, which the router guarantees). ``robot_telemetry`` (robot ->
observer only): chromosome, fitness and event of the tick, for displays and the stop rule.
Every table code is range-checked by the codec: a message out of range is dropped and counted.
A robot may stand still (action ``STOPPED``) and have no genome (telemetry words -1): the
chapter's rule never does, other rules (:mod:`evomas.agents.swarm.rule`) may.
"""

from dataclasses import replace

from evomas.agents.swarm.rule import OBSERVATIONS
from evomas.agents.swarm.tables import N_WORDS, STOPPED, Action, Event, Kind, State
from evomas.bus.codec import Field, Schema, register

MAX_INBOX = 256
CHROMOSOME = Field.code(Action, (N_WORDS,))
GENOME = Field("array", "int64", (N_WORDS,), lo=STOPPED, hi=int(max(Action)))  # a chromosome, or -1 words: none
INBOX_COLUMNS = ("in_kind", "in_src", "in_dst", "in_fitness", "in_chrom")

SENSE = register(Schema("robot_sense", {
    "state": Field.code(State), "forward": Field("float"),
    "in_kind": Field.code(Kind, (-1,), MAX_INBOX), "in_src": Field("array", "int64", (-1,), MAX_INBOX),
    "in_dst": Field("array", "int64", (-1,), MAX_INBOX),
    "in_fitness": Field("array", "float64", (-1,), MAX_INBOX),
    "in_chrom": Field.code(Action, (-1, N_WORDS), MAX_INBOX),
    **{name: replace(seen.field, required=False) for name, seen in OBSERVATIONS.items()}}, same_length=INBOX_COLUMNS))
ACT = register(Schema("robot_act", {
    "action": Field("int", lo=STOPPED, hi=int(max(Action))), "out_kind": Field.code(Kind), "out_dst": Field("int"),
    "out_fitness": Field("float"), "out_chrom": CHROMOSOME}))
TELEMETRY = register(Schema("robot_telemetry", {
    "chrom": GENOME, "fitness": Field("float"), "crossovers": Field("int"),
    "mutations": Field("int"), "event": Field.code(Event), "partner": Field("int")}))
