# copilot-synth tier "scenes" (docs/simulator.md): the paper's scene variety (160 scenes, more than
# the paper's 100) at about synth_small's number of attempted walks, so about its training windows and
# generation time. Its split is scene-held-out (splits/synth_scenes.sim2.v2.json): val is whole scenes
# in neither train nor a test subset, and the unseen-scenes test subset holds 32 scenes.
defaults:
  - base/synth@_here_
  - _self_
name: synth_scenes
# What generating it took, measured (`run` says so before it generates).
expected: "5.1 GB, 4 min 24 s to 8 min 26 s at 2 workers on a 2-core AMD EPYC with nothing else running"
# The split version `copilot-bench make-split` writes (benchmark/data/splits.py): v2, val made of whole scenes.
split_version: 2
generator:
  name: synth_scenes
  seed: 19
  num_scenes: 160
  sequences_per_scene: 16
