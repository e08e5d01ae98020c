"""The agents: robot rule and actor, joint rule and actor, GA operators; below them what the
agents and the world both read (body description, geometry, random draws, the chapter's tables)."""
