"""The message bus: keys, codec, Zenoh configuration, router with access control, actors, launcher, recorder."""
