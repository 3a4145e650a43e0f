# Scenes never seen in training (the paper's "Unseen Motions & Scenes").
name: unseen_scenes
subset: test_unseen_scenes
title: "Unseen Motions & Scenes"
# Column suffix in the tables.
short: "M&S"
# Share of collisions the paper's closed-loop controller avoids here (Sec. 5.4: unseen scenes).
paper_avoided: 0.29
