"""The world: arena physics and sensing, the body's measures, world actors and their recordings."""
