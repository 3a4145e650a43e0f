"""The adapters shipped with copilot-bench (registered lazily in benchmark.registry)."""
