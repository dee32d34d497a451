"""The engine: FMU instances, in-process sources, one stepping loop and its observers
(recording, pacing, progress), the libcosim driver. Knows nothing of scenarios or systems."""
