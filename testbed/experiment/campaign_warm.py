"""The warm-up of a LocalCluster campaign's workers, done once before they exist
(docs/campaigns.md, "Execution").

The process that the workers are forked from (:func:`testbed.experiment.campaign.prestart_workers`,
multiprocessing's forkserver) imports this module as its preload: the import imports the
testbed and flies the workers' warm-up run (:func:`testbed.experiment.campaign.warm_up`) in
that process, so that every worker forked from it starts with the imports done and the
compiled kernels loaded, instead of each paying them. Import it nowhere else: importing it
is the warm-up.
"""

from __future__ import annotations

from testbed.experiment.campaign import warm_up

try:
    warm_up()
except Exception:  # noqa: BLE001 — each worker then warms itself and reports its own error
    WARM = False
else:
    WARM = True  # the forked workers skip their own warm-up (campaign.dask_setup)
