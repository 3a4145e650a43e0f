# Scenes never seen in training (the paper's "Unseen Motions & Scenes").
name: unseen_scenes
subset: test_unseen_scenes
title: "Unseen Motions & Scenes"
