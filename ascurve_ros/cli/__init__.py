"""
The ``ascurve`` command line (console script ``ascurve = ascurve_ros.cli.entry:main``).

- :mod:`.entry`: the console script (Ctrl-C anywhere: one line, exit code 130).
- :mod:`.main`: the command table, dispatch, errors and exit codes.
- :mod:`.output`: JSON, aligned key/value lines, markdown tables.
- :mod:`.design`: tune, plan, residual, sensitivity, map.
- :mod:`.demo`: the paper's experiment with the nodes as processes.
- :mod:`.analyze`: a recorded bag, move by move.
- :mod:`.prepare`: compile the robust tuner's kernels ahead of a node's start.
"""
