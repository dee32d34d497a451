"""Tuning controller gains: search space (space), optimiser loop with hard
constraints and resumable state (engine), the co-simulation objective
(objective) and the output files (outputs)."""
