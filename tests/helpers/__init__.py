"""Helpers of the tests (not test modules): ``scenario_files`` (shipped scenarios copied
next to the session's FMUs), ``fmu_fuzz`` (the FMU driver run in a process of its own) and
``dask_processes`` (a `dask scheduler` and `dask worker` processes on 127.0.0.1)."""
