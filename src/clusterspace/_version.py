"""The version of clusterspace: here only (``pyproject.toml`` reads it; ``clusterspace.__version__``)."""

__version__ = "0.1.0"
