"""Message types of the swarm robots (their only language on the bus).

``robot_sense`` (world -> robot): the table 1 state, the encoders' forward distance of the
last cycle, and the IR messages delivered this tick (M of them, M <= MAX_INBOX).
``robot_act`` (robot -> world): the table 2 action and the IR message to send (the world
stamps its sender from the key, which the router guarantees). ``robot_telemetry`` (robot ->
observer only): chromosome, fitness and event of the tick, for displays and the stop rule.
"""

from bus.codec import Field, Schema, register

MAX_INBOX = 256

SENSE = register(Schema("robot_sense", {
    "state": Field("int"), "forward": Field("float"),
    "in_kind": Field("array", "int64", (-1,), MAX_INBOX), "in_src": Field("array", "int64", (-1,), MAX_INBOX),
    "in_dst": Field("array", "int64", (-1,), MAX_INBOX),
    "in_fitness": Field("array", "float64", (-1,), MAX_INBOX),
    "in_chrom": Field("array", "int64", (-1, 5), MAX_INBOX)}))
ACT = register(Schema("robot_act", {
    "action": Field("int"), "out_kind": Field("int"), "out_dst": Field("int"),
    "out_fitness": Field("float"), "out_chrom": Field("array", "int64", (5,))}))
TELEMETRY = register(Schema("robot_telemetry", {
    "chrom": Field("array", "int64", (5,)), "fitness": Field("float"), "crossovers": Field("int"),
    "mutations": Field("int"), "event": Field("int"), "partner": Field("int")}))
