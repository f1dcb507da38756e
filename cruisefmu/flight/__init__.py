"""Flight knowledge: trim, linearization, the plant, the engine-FMU adapter, the
monolithic reference model, and the trim as a co-simulation initializer.

``INITIALIZERS`` are the initializer plug-ins flight offers to a scenario's
``[initial]`` table; pass them to ``cruisefmu.cosim.scenario_file.load`` (the API
does). Nothing is registered on import.
"""

INITIALIZERS = {"trim": "cruisefmu.flight.initializer:TrimInitializer"}
