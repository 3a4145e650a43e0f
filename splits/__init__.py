"""Versioned split files, one per dataset tier (shipped as benchmark.splits)."""
