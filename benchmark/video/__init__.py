"""Real videos: read and resample them to the model's clock (``reader``), draw heatmap overlays
(``render``), and run a root-view checkpoint over a sliding window (``predict``)."""
