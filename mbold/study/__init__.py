"""The study that runs the science: the presets and each notebook's manifest, the session
a notebook opens, one run through papermill, scheduling on Dask, records, provenance,
the budget and the machine (``python -m mbold run``: ``runner``)."""
