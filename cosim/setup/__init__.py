"""What a run is made of: scenarios, systems, the parameter pipeline, SSP packages,
FMU building and documentation."""
