# Tests: two tiny scenes, a few steps.
seed: 0
scenes: {indoor: 1, outdoor: 1, seed_base: 2000000, sequences: 2, frames: 4, width: 48, height: 32}
width: 4
norm: batch
steps: 6
image_height: 32
scenes_per_batch: 2
frames_per_scene: 2
ckpt_every: 3
