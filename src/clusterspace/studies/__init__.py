"""Studies: randomized scenarios run with the batch engine and summarised (``clusterspace study``)."""
