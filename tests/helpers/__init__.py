"""Helpers of the tests (not test modules): ``scenario_files`` (shipped scenarios copied
next to the session's FMUs) and ``fmu_fuzz`` (the FMU driver run in a process of its own)."""
