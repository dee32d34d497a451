"""Shift-actuator models and control laws (standard library only; ship inside the FMUs)."""
