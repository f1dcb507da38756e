"""SSP 1.0 (System Structure and Parameterization) in both directions: ``read`` makes a
``Scenario`` record of a package, ``write`` a package of a checked system. Parsing is
apart from running, as in fmpy's ``ssp`` package."""
