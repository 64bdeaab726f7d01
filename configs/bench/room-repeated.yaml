# Frozen from config 'room-repeated' (digest 959be8102919) by `simscenes export-scene`.
name: room-repeated-frozen
seed: 103
scene:
  kind: mesh
  mesh:
    path: ../../assets/simscenes-bench-v1/room-repeated/scene.glb
    sha256: f7db4ad5784c4bee9689e555a26ae70f2090f4e322f251c3ae69b2dff3ad1851
    up_axis: y
    floor_z: 0.0
    enclosed: true
  textures:
    style: repeated
    px_per_m: 32.0
    max_size: 256
    repeat_tile_m: 0.5
camera:
  width: 160
  height: 120
  fov_y_deg: 60.0
  fx: null
  fy: null
  cx: null
  cy: null
  znear: 0.05
  zfar: 1000.0
trajectory:
  speed_mps: 0.3
  fps: 10.0
  frame_step: 1
  height_range:
  - 1.2
  - 1.8
  pitch_range_deg:
  - -15.0
  - 10.0
  yaw_offset_deg: 60.0
  jitter_deg: 0.5
  jitter_m: 0.005
  min_clearance_m: 0.4
  min_view_depth_m: 0.3
  test_stray_m: 0.25
  test_stray_deg: 8.0
  max_attempts: 200
  from:
    train:
    - ../../assets/simscenes-bench-v1/room-repeated/trajectories/train/seq-00.tum
    - ../../assets/simscenes-bench-v1/room-repeated/trajectories/train/seq-01.tum
    - ../../assets/simscenes-bench-v1/room-repeated/trajectories/train/seq-02.tum
    - ../../assets/simscenes-bench-v1/room-repeated/trajectories/train/seq-03.tum
    test:
    - ../../assets/simscenes-bench-v1/room-repeated/trajectories/test/seq-00.tum
    - ../../assets/simscenes-bench-v1/room-repeated/trajectories/test/seq-01.tum
    train_sha256:
    - 80d320812e03798c0d4995952f54f904a62bb08e6f399c2770d6b1cc1289ac2e
    - 7a07cbbd9f9b25055032cc85429aca75a99be8aa60aadfa0f82273c611f16b7b
    - 9da97d6eae80955735ef23c1461891d05b9cdebd0b5e9419101feb7b3df584dc
    - d4e17a3bebf46c28437f44acae730fae46c49ff4aff5683bc06408bd96113193
    test_sha256:
    - 1c935c90f7f0a873a732ddf2671e6fc344505602032c8373a2e37e44da053447
    - 958689ce3007caf2be5862f05e14d4363aeceab4cba8480b83b88d5f12b99934
occluders:
  count: 0
  kinds:
  - person
  - box
  size_range:
  - 0.5
  - 1.8
  speed_range:
  - 0.3
  - 1.2
  motion: waypoints
  splits: test
  coverage_target: null
  coverage_tolerance: 0.05
render:
  renderer: raster
  ambient: 0.35
  mitsuba_variant: auto
  path:
    spp: 16
    max_depth: 5
    exposure_ev: 0.0
    sun_intensity: 3.0
    sky_intensity: 1.0
    lamp_intensity: 60.0
    lamp_dimming:
    - 1.0
    - 1.0
    lamps_off_probability: 0.0
    window_intensity: 15.0
  sensor:
    noise_std: 0.0
    exposure_jitter_ev: 0.0
    motion_blur: 0.0
    motion_blur_samples: 4
