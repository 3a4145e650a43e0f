# copilot-synth pretraining corpus (docs/simulator.md, docs/protocol.md "The backbone"): the shared
# settings of data/base/synth.yaml with its own seed, so its 120 scenes are none of the benchmark tiers'
# (each scene is fixed by (seed, index)). Only `copilot-bench pretrain pretrain.corpus=synth_pretrain` reads it, for the
# self-supervised depth pretext; it has no split file and is never trained or evaluated on.
defaults:
  - base/synth@_here_
  - _self_
name: synth_pretrain
# What generating it took, measured (`run` says so before it generates).
expected: "2.8 GB, 6 min 49 s at 2 workers on a 2-core AMD EPYC"
# A pretraining corpus: commands that need a split (run, avoid, score, ...) refuse it up front.
corpus: true
generator:
  name: synth_pretrain
  seed: 17
  num_scenes: 120
  sequences_per_scene: 12
