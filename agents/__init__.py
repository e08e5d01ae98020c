"""The agents: robot rule and actor, joint rule and actor, GA operators."""
