"""copilot-bench: collision prediction and localization from multi-view egocentric video."""
__version__ = "0.1.0"
