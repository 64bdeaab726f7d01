# Paper Table I, outdoors: with < 1% labels from a real SfM reconstruction (sparse, noisy,
# clustered at features), does the coordinate-only baseline fail where the constraint network
# does not? And is it the noise, the sparsity or the scale? A Cambridge-scale street (tens of
# metres, sky without labels). Settings separate the three: exact dense labels; SfM labels at
# their own density and at 1%; SfM's own cells with exact labels (sfm-exact: the pattern without
# the noise); random exact cells at 1%.
name: outdoor-sparsity
scene: ../scenes/outdoor.yaml
train: ../train/cpu-small.yaml
axis_label: labelled cells of the stride-8 grid (%)
seeds: [0, 1, 2]
settings:
  - {name: dense, value: 100, train: {sparsity: dense}}
  - {name: sfm, value: 10, train: {sparsity: sfm}}  # x position: SfM's typical share here (see info)
  - {name: sfm-1pct, value: 1, train: {sparsity: "sfm:0.01"}}
  - {name: sfm-exact-1pct, value: 0.9, train: {sparsity: "sfm-exact:0.01"}}
  - {name: exact-1pct, value: 1.1, train: {sparsity: "fraction:0.01"}}
variants:
  - {name: baseline-pnp, train: {losses: {ld: 0, pose: 0, along: 0, across: 0}}, estimators: [pnp-ransac, pnp-poselib]}
  - {name: baseline-rigid, train: {losses: {pose: 0, along: 0, across: 0}, weights_head: uniform}, estimators: [kabsch-uniform]}
  - {name: plus-pose, train: {losses: {along: 0, across: 0}}, estimators: [kabsch-weighted]}
  - {name: plus-along, train: {losses: {across: 0}}, estimators: [kabsch-weighted]}
  - {name: full, estimators: [kabsch-weighted]}
# ema_decay 0: cpu-small's weight average lags too much for 1500-step runs.
sizes:
  quick:  # 96x80 on a 30 m street: SfM still triangulates a few hundred points
    seeds: [0]
    dataset: {camera: {width: 96, height: 80}, scene: {outdoor: {street_length: 30.0, buildings_per_side: 2, street_furniture: 4}},
              trajectory: {train: {sequences: 2, frames: 8}, test: {sequences: 1, frames: 4}}}
    train: {ema_decay: 0, steps: 6, image_height: 80, width: 4, frame_step: 1, frames_per_sequence: 4, ckpt_every: 6, eval_every: 0, losses: {pose_warmup_steps: 0}}
  cpu:  # 25 cells x 1500 steps (0.2 s/step) ~ 2.1 h per seed on 2 cores, plus one SfM run per seed
    seeds: [0]
    dataset: {trajectory: {train: {sequences: 4, frames: 100}, test: {sequences: 2, frames: 50}}}
    train: {ema_decay: 0, steps: 1500, eval_every: 0}
  paper:
    dataset: {camera: {width: 640, height: 480}}
    train: {ema_decay: 0, steps: 100000, image_height: 480, width: 32, norm: none, frame_step: 1, lr: 1.0e-4, weight_decay: 5.0e-4, rotation_deg: 30.0,
            lr_schedule: constant, losses: {relative_reduction: sum, pose_warmup_steps: 0}, eval_every: 0}
