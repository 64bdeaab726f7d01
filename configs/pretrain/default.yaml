# The shipped encoder (assets/encoder/simscenes-enc-v1.pt): 8 indoor + 4 outdoor procedural
# scenes with seeds 1000000-1000011 (disjoint from every shipped config and sweep), texture
# styles cycled rich/rich/repeated/plain, 2 x 40 frames each at 160x120; width 16 with batch
# norm (the cpu-frozen preset's), L3D + LD, cosine lr from 1e-3.
seed: 0
scenes: {indoor: 8, outdoor: 4, seed_base: 1000000, sequences: 2, frames: 40, width: 160, height: 120}
width: 16
norm: batch
steps: 4000
image_height: 120
scenes_per_batch: 4
frames_per_scene: 4
lr: 1.0e-3
rotation_deg: 10.0
colour_jitter: 0.2
ckpt_every: 200
