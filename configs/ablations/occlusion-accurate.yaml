# The occlusion sweep (occlusion.yaml) in the regime of the most accurate 2-core preset
# (cpu-accurate, issue 32): the shipped encoder frozen, exact augmentation labels, 10000 steps,
# 16 x 100 mapping frames. Settings and variants are occlusion.yaml's.
# `--size cpu`: 2 variants x 5 seeds x 10000 steps ~ 4 h on 2 cores (all 80 cells run by 2026-12-18, see RESULTS).
name: occlusion-accurate
scene: ../scenes/indoor-v1.yaml
train: ../train/cpu-accurate.yaml
axis_label: test-time occluder coverage (%)
seeds: [0, 1, 2, 3, 4]
methods: [scr-paper, sift-pnp]
settings:
  - {name: cov00, value: 0, eval_dataset: {occluders: {count: 0}}}
  - {name: cov10, value: 10, eval_dataset: {occluders: {count: 2, splits: test, coverage_target: 0.10}}}
  - {name: cov20, value: 20, eval_dataset: {occluders: {count: 2, splits: test, coverage_target: 0.20}}}
  - {name: cov40, value: 40, eval_dataset: {occluders: {count: 3, splits: test, coverage_target: 0.40}}}
variants:
  - {name: train-clean, estimators: [kabsch-uniform, kabsch-weighted, pnp-ransac]}
  - name: train-occluded-static-map
    dataset: {occluders: {count: 2, splits: train, size_range: [0.8, 1.8]}}
    train: {labels: static_map}
    estimators: [kabsch-uniform, kabsch-weighted, pnp-ransac]
sizes:
  quick:  # 96x80 (CI smoke): the encoder keeps its width; 6 steps on single buffered views
    seeds: [0]
    dataset: {camera: {width: 96, height: 80}, scene: {indoor: {size_min: [4.0, 3.5, 2.5], size_max: [4.5, 4.0, 2.6], furniture_per_room: 3}, textures: {px_per_m: 32, max_size: 256}},
              trajectory: {train: {sequences: 2, frames: 8}, test: {sequences: 1, frames: 4}, speed_mps: 0.4}}
    train: {steps: 6, image_height: 80, frame_step: 1, frames_per_sequence: 4, buffer_augmentations: 1, ckpt_every: 6, eval_every: 0, losses: {pose_warmup_steps: 0}}
  cpu:
    dataset: {trajectory: {train: {sequences: 16, frames: 100}, test: {sequences: 2, frames: 50}}}
    train: {eval_every: 0}
