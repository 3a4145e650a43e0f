# New sequences in training scenes (the paper's "Unseen Motions").
name: unseen_motions
subset: test_unseen_motions
title: "Unseen Motions"
