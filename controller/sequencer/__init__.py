"""The sequencer: PackML engine, messages, the inspection cycle, heartbeat, result codes."""
