"""Evaluation: what ``run``, ``score``, ``compare``, ``figures``, ``avoid`` and ``predict`` share.

Building an adapter from the composed config, opening the dataset and split, the window
loaders, the portable checkpoint, predicting a split and writing a run's evaluation folder.
Nothing here trains, so training (``benchmark.train``) sits above this package and imports it.
"""
