"""Training and evaluation with Lightning: losses, the module, protocols."""
