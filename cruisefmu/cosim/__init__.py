"""Generic co-simulation: scenarios, the checked system, FMU instances, algorithms,
execution, recording and SSP. Knows no aircraft."""
