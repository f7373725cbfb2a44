"""Speed-against-accuracy charts (issue 6): ``make charts`` runs every script here.

Each script measures all its methods or settings in one run, writes its data as JSON and CSV
(with :func:`chartio.machine_info`) and plots from the data file into ``docs/charts/``.
"""
