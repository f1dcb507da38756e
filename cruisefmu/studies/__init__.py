"""Design and studies: the autopilot design, the paper study, sweeps (see docs/decisions.md
for the map). ``paper_data`` holds the paper's numbers; every other module imports them."""
