# The two-stage fit (docs/results/accuracy.md, "Accuracy, third round"; a departure from the
# paper's one joint objective, whose faithful form is `paper`): the shipped pretrained encoder
# frozen whole, its features buffered under 8 augmentations per frame; stage A (4000 steps) fits a
# shared per-cell trunk (128 -> 512 -> 512 -> 512 -> xyz + depth, ACE's head form) on the labels
# alone (L3D + LD), 4096 labelled cells a step drawn across the whole buffer, one-cycle lr up to
# 5e-3; stage B (6000 steps) is the paper's joint objective on whole frames in 4 x 4 batches (the
# batch shape measured better than 2 x 8 on three unseen rooms), the weight head at 3e-3 (cosine)
# and the trunk at a tenth of it. Wants many mapping frames (`--set trajectory.train.sequences=16`).
# Measured on unseen rooms 31337 and 16180 (docs/results/accuracy.md): its map reads 2.2-2.8x better
# by PnP than cpu-accurate's at 4 x 4, its weighted-Kabsch pose is 1.3-1.8x worse (stage A is
# under-trained for its buffer); not yet the preset to use.
steps: 10000
image_height: 120
sequences_per_batch: 4
frames_per_sequence: 4
frame_step: 2
width: 16
norm: batch
encoder: pretrained
buffer_augmentations: 8
adapt_blocks: 0
augment_labels: exact
trunk_width: 512
trunk_layers: 3
stage_a_steps: 4000
stage_a_cells: 4096
stage_a_lr: 5.0e-3
stage_b_trunk_lr: 0.1
lr: 3.0e-3
lr_schedule: cosine
weight_decay: 0.0
rotation_deg: 10.0
colour_jitter: 0.1
ema_decay: 0.99
losses: {relative_reduction: mean, pose_warmup_steps: 500}
log_every: 50
ckpt_every: 500
eval_every: 1000
