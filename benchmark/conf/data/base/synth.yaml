# What every copilot-synth tier shares (docs/simulator.md). A tier, benchmark/conf/data/<tier>.yaml,
# extends this file (its defaults list) and sets the ??? keys: its name, seed and size
# (sequences_per_scene counts attempted rollouts). Keys under generator: are exactly
# benchmark.sim.config.SynthConfig's fields.
name: ???
kind: synth
generator:
  name: ???
  seed: ???
  num_scenes: ???
  sequences_per_scene: ???
  image_size: 64
  fov_deg: 90.0
  rooms: [1, 4]
  furniture: [15, 40]
  speed: [0.6, 1.6]
  height: [1.5, 1.95]
  girth: [0.85, 1.2]
  aim_fraction: 0.85
  aim_seconds: [1.5, 10.0]
  turn_rate_deg: 30.0
  contact_samples: 12
  contact_sample_radius: 0.08
  visibility_tolerance: 0.08
