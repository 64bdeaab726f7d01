# The headline cells (sparsity-headline.yaml, paper Table I) in the regime of the most accurate
# 2-core preset (cpu-accurate, issue 32): the shipped encoder frozen, 10000 steps, 16 x 100
# mapping frames. Both settings use nearest-cell augmentation labels: exact ones need
# full-resolution labels, which 15 labelled cells per frame do not have, and the two settings
# must differ only in sparsity.
# `--size cpu`: 2 settings x 2 variants x 5 seeds x 10000 steps ~ 3-7 h on 2 cores (35 min a seed on the faster VM; all 5 run, see RESULTS).
name: sparsity-headline-accurate
scene: ../scenes/indoor-v1.yaml
train: ../train/cpu-accurate.yaml
axis_label: labelled cells of the stride-8 grid (%)
seeds: [0, 1, 2, 3, 4]
methods: [scr-paper, sift-pnp]
settings:
  - {name: dense, value: 100, train: {sparsity: dense, augment_labels: nearest-cell}}
  - {name: count15, value: 5, train: {sparsity: "count:15", augment_labels: nearest-cell}}
variants:
  - {name: baseline-rigid, train: {losses: {pose: 0, along: 0, across: 0}, weights_head: uniform}, estimators: [kabsch-uniform]}
  - {name: full, estimators: [kabsch-weighted, kabsch-uniform]}
sizes:
  quick:  # 96x80 (CI smoke): the encoder keeps its width; 6 steps on single buffered views
    seeds: [0]
    dataset: {camera: {width: 96, height: 80}, scene: {indoor: {size_min: [4.0, 3.5, 2.5], size_max: [4.5, 4.0, 2.6], furniture_per_room: 3}, textures: {px_per_m: 32, max_size: 256}},
              trajectory: {train: {sequences: 2, frames: 8}, test: {sequences: 1, frames: 4}, speed_mps: 0.4}}
    train: {steps: 6, image_height: 80, frame_step: 1, frames_per_sequence: 4, buffer_augmentations: 1, ckpt_every: 6, eval_every: 0, losses: {pose_warmup_steps: 0}}
  cpu:
    dataset: {trajectory: {train: {sequences: 16, frames: 100}, test: {sequences: 2, frames: 50}}}
    train: {eval_every: 0}
