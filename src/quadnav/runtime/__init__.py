"""The runtime: the navigator that composes the stages, and its telemetry."""
