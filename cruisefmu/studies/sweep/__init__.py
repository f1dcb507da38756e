"""``cruisefmu sweep``: many runs of one scenario on Dask (docs/sweeps.md).

* ``spec``: the sweep file (``load_sweep``), its cases, a case applied to the base scenario;
* ``cases``: one run in this process and its summary row (``run_case``, ``warm_up``);
* ``summary``: DIR/summary.csv, appended run by run, read for a resume, compacted;
* ``executor``: ``run_sweep`` on a Dask client given or made (``local_client``, ``connect``);
* ``plots``: every metric against each varied axis.
"""
