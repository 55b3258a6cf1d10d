"""lbdem: job service, result reader, plots and command-line client for the lbdem solver."""

__version__ = "0.1.0"
