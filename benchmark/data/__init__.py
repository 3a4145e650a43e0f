"""Datasets on disk, splits and the PyTorch loader (docs/spec.md §4)."""
