"""Design and studies: the autopilot design, the paper study, sweeps, plots."""
