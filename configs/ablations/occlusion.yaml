# Paper Table II / weights question: do learned weights absorb dynamic occluders unseen in
# training? Test-time occluder coverage x estimator, for a model trained without occluders
# and one trained with occluders under static-map labels (the realistic label noise).
name: occlusion
scene: ../scenes/indoor-v1.yaml
train: ../train/cpu-small.yaml
axis_label: test-time occluder coverage (%)
seeds: [0, 1, 2]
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
# ema_decay 0: cpu-small's weight average lags too much for 1500-3000-step runs.
sizes:
  quick:  # 96x80: 120 stride-8 cells, so fraction:0.01 still labels one cell per frame
    seeds: [0]
    dataset: {camera: {width: 96, height: 80}, scene: {indoor: {size_min: [4.0, 3.5, 2.5], size_max: [4.5, 4.0, 2.6], furniture_per_room: 3}, textures: {px_per_m: 32, max_size: 256}},
              trajectory: {train: {sequences: 2, frames: 8}, test: {sequences: 1, frames: 4}, speed_mps: 0.4}}
    train: {ema_decay: 0, steps: 6, image_height: 80, width: 4, frame_step: 1, frames_per_sequence: 4, ckpt_every: 6, eval_every: 0, losses: {pose_warmup_steps: 0}}
  cpu:  # trains 2 variants x 3 seeds x 3000 steps (shared by the 4 settings) ~ 1.2 h on 2 cores
    seeds: [0, 1, 2]
    dataset: {trajectory: {train: {sequences: 4, frames: 100}, test: {sequences: 2, frames: 50}}}
    train: {ema_decay: 0, steps: 3000, eval_every: 0}
  paper:
    dataset: {camera: {width: 640, height: 480}}
    train: {ema_decay: 0, steps: 100000, image_height: 480, width: 32, norm: none, frame_step: 1, lr: 1.0e-4, weight_decay: 5.0e-4, rotation_deg: 30.0,
            lr_schedule: constant, losses: {relative_reduction: sum, pose_warmup_steps: 0}, eval_every: 0}
