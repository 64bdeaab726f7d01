# simscenes-bench-v1 source: a 60 m street between facades, open sky (Cambridge-like scale).
name: street
seed: 105
scene:
  kind: outdoor
  outdoor: {street_length: 60.0, street_width: 16.0, buildings_per_side: 4, street_furniture: 12}
  textures: {style: rich, px_per_m: 12, max_size: 256}
camera: {width: 160, height: 120, fov_y_deg: 55}
trajectory:
  train: {sequences: 4, frames: 150}
  test: {sequences: 2, frames: 60}
  speed_mps: 1.2
  fps: 5
  height_range: [1.5, 1.8]
  pitch_range_deg: [-5.0, 15.0]
  min_clearance_m: 1.0
  min_view_depth_m: 1.0
  test_stray_m: 1.0
