# copilot-synth probe tier (docs/protocol.md, "Choosing the default tier"): 40 scenes of a seed of its
# own, so none is a scene of any other tier. It judges one decision only, which tier the board is made
# on; it has no split, nothing trains on it, and only `evaluate ... subset=all` reads it.
defaults:
  - base/synth@_here_
  - _self_
name: synth_probe
# What generating it took, measured (`run` says so before it generates).
expected: "1.0 GB, 2 min 57 s at 1 worker on a busy 2-core AMD EPYC"
corpus: true
generator:
  name: synth_probe
  seed: 23
  num_scenes: 40
  sequences_per_scene: 12
