# simscenes-bench-v1 source: one furnished 6-7 m room, one small tile repeated per surface kind (ambiguous).
name: room-repeated
seed: 103
scene:
  kind: indoor
  indoor: {rooms: 1, size_min: [6.0, 5.0, 2.8], size_max: [7.0, 6.0, 3.0], furniture_per_room: 8}
  textures: {style: repeated, px_per_m: 32, max_size: 256}
camera: {width: 160, height: 120, fov_y_deg: 60}
trajectory:
  train: {sequences: 4, frames: 200}
  test: {sequences: 2, frames: 100}
  speed_mps: 0.3
  fps: 10
