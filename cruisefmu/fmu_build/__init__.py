"""``cruisefmu build``: the four FMUs made from the model code in components/.

``build`` writes the archives (model description, bundle, runtime), ``carried_python``
collects the CPython an FMU carries, ``native`` compiles the runtime in C
(``cruisefmu/native/``). Callers import from the module that does the job.
"""
