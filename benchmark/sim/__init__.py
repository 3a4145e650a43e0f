"""copilot-synth: the embedded MuJoCo simulator (scenes, body, motion, cameras, collision)."""
