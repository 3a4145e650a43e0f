# New sequences in training scenes (the paper's "Unseen Motions").
name: unseen_motions
subset: test_unseen_motions
title: "Unseen Motions"
# Column suffix in the tables.
short: "M"
# Share of collisions the paper's closed-loop controller avoids here (Sec. 5.4: training scenes).
paper_avoided: 0.35
