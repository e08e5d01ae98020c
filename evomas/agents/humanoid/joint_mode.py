"""How a joint plays its waves, decided from its settings alone: compiled from the message
bytes (:mod:`evomas.agents.humanoid.joint_wave`) or interpreted. Its own module, importing
nothing of numba, because the joint's process decides it before numba is first imported
(:mod:`evomas.agents.humanoid.joint_process`) and the joint's actor asks it again."""

from __future__ import annotations


def takes_compiled_path(params: dict) -> bool:
    """Whether a joint with the settings ``params`` (:class:`evomas.agents.humanoid.joint_actor.JointSettings` as a
    dict, as its ``--params`` JSON) plays its waves compiled: asked for, lockstep, no link faults."""
    return bool(params.get("compiled", False) and params.get("clock", "lockstep") == "lockstep"
                and not params.get("link_loss", 0.0) and not params.get("link_delay", 0))
