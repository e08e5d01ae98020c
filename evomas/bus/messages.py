"""Message types of the bus itself (heartbeats, lifecycle control, the demo ping-pong)."""

from evomas.bus.codec import Field, Schema, register

HEARTBEAT = register(Schema("heartbeat", {"seq": Field("int"), "pid": Field("int")}))
CONTROL = register(Schema("control", {"command": Field("str", max_len=32)}))
# The demo world publishes a tick with a value; each demo actor answers with value + its id.
DEMO_TICK = register(Schema("demo_tick", {"value": Field("float")}))
DEMO_ACT = register(Schema("demo_act", {"value": Field("float"), "name": Field("str", max_len=64)}))
PROGRESS = register(Schema("progress", {"max_ticks": Field("int"), "held": Field("bool")}))
