"""Datasets on disk, splits and the PyTorch loader (DESIGN §4)."""
