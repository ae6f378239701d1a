"""Robot adapters: one interface for the simulator and for real robots."""
