# simscenes-bench-v1 source: three 5 m rooms in a row joined by doors, rich textures.
name: multiroom
seed: 104
scene:
  kind: indoor
  indoor: {rooms: 3, size_min: [5.0, 4.0, 2.7], size_max: [5.5, 4.5, 2.9], furniture_per_room: 5}
  textures: {style: rich, px_per_m: 32, max_size: 256}
camera: {width: 160, height: 120, fov_y_deg: 60}
trajectory:
  train: {sequences: 4, frames: 200}
  test: {sequences: 2, frames: 100}
  speed_mps: 0.3
  fps: 10
