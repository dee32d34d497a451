"""The project's version for cosim's own use (a bundle's name, an exporter's
folder): the one pyproject.toml gives, as shiftact.model_description reads it
(installed metadata, else the checkout's pyproject.toml), the same value the
FMUs' modelDescriptions carry. No module reads the metadata itself."""

from shiftact.model_description import VERSION

__all__ = ["VERSION"]
