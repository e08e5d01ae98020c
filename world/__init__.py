"""The world: arena physics and sensing, the humanoid body, world actors, the recorder."""
