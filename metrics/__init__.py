"""navsim_lite.metrics: NAVSIM's PDMS / EPDMS sub-metrics, one module per metric, each owning its metric
end to end behind one signature (`navsim_lite.metrics.base`): pure functions over batched arrays
(proposals x time x ...), with the shapes in their docstrings. `pdms` and `epdms` list the metrics of each
score and aggregate them. No torch."""
