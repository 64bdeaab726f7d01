# Faithful to the paper (Sec. IV-B): 480 px input height, 2 sequences x 8 frames, Adam
# (0.9, 0.999, 1e-8), weight decay 5e-4, lr 1e-4, all loss weights 1 (relative terms summed
# over pairs, Eqs. 9-10), rotation augmentation [-30, 30] deg, colour jitter, no scaling.
# The paper gives no step count or channel widths; `steps` and `width` are our choices. GPU:
# the network runs in bf16 autocast (the Kabsch alignment and pose terms stay float64),
# channels-last, with 4 DataLoader processes preparing batches into pinned memory.
steps: 100000
image_height: 480
sequences_per_batch: 2
frames_per_sequence: 8
width: 32
lr: 1.0e-4
betas: [0.9, 0.999]
eps: 1.0e-8
weight_decay: 5.0e-4
rotation_deg: 30.0
colour_jitter: 0.1
losses: {l3d: 1.0, ld: 1.0, pose: 1.0, along: 1.0, across: 1.0, relative_reduction: sum}
log_every: 50
ckpt_every: 1000
amp: bf16
channels_last: true
loader_workers: 4
