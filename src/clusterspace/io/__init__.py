"""Files: mission files (:mod:`.missions`, read strictly with :mod:`.reader`), a run's files
(:mod:`.runs`: metrics, trajectory, log) and its MCAP log with the live Foxglove view (:mod:`.mcap`).
Only this package and :mod:`clusterspace.cli` touch the file system."""
