"""Helpers of the tests (not test modules): ``scenario_files`` (shipped scenarios copied
next to the session's FMUs), ``fmu_fuzz`` (the FMU driver run in a process of its own) and
``fmu_checks`` (fmpy's validation and ``fmutool -check``)."""
