"""cruisefmu: the ANCE cruise autopilot study as FMI 2.0 co-simulation components."""
__version__ = "0.1.0"
