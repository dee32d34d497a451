"""The engine: FMU instances, in-process sources, one stepping loop (in Python, and in C
over compiled FMUs: the stepping kernel) and its observers
(recording, pacing, progress), the libcosim driver. Knows nothing of scenarios or systems."""
