"""Flight knowledge above the co-simulation layer: trim, linearization, the plant,
the engine-FMU adapter and the monolithic reference."""
