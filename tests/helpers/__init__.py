"""Helpers of the tests (not test modules): ``scenario_files`` (shipped scenarios copied
next to the session's FMUs), ``fmu_fuzz`` (the FMU driver run in a process of its own),
``fmu_checks`` (fmpy's validation and ``fmutool -check``) and ``dask_processes`` (a `dask
scheduler` and `dask worker` processes on 127.0.0.1)."""
