# Frozen from config 'room-rich' (digest 00a74bca7b5c) by `simscenes export-scene`.
name: room-rich-frozen
seed: 101
scene:
  kind: mesh
  mesh:
    path: ../../assets/simscenes-bench-v1/room-rich/scene.glb
    sha256: 78460bdf0bb55cccf8023061a4d0aff3ff50fd7695d869d0f18c8b76369ffd64
    up_axis: y
    floor_z: 0.0
    enclosed: true
  textures:
    style: rich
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
    - ../../assets/simscenes-bench-v1/room-rich/trajectories/train/seq-00.tum
    - ../../assets/simscenes-bench-v1/room-rich/trajectories/train/seq-01.tum
    - ../../assets/simscenes-bench-v1/room-rich/trajectories/train/seq-02.tum
    - ../../assets/simscenes-bench-v1/room-rich/trajectories/train/seq-03.tum
    test:
    - ../../assets/simscenes-bench-v1/room-rich/trajectories/test/seq-00.tum
    - ../../assets/simscenes-bench-v1/room-rich/trajectories/test/seq-01.tum
    train_sha256:
    - cc3d765f3b6cd76965d035ce676faa6a8eb08206aa658b4e8087213f3a21020c
    - 384cf172d983c3bdb6be2f262c4a337d4b4e9a4305771697e191dc5d7f363409
    - d96a784b060cef302060a6bd15b4fdc7e17fc85e4bb26d089709936749daaa3b
    - 9b865425b21e770202aa42511ed93be371951ae5bd5d70d2eed9bd5484edca26
    test_sha256:
    - 876c1ff9cd1264860475efc73e44edc8dd51cbab262a3d84d3d40faffabcff70
    - 8592cef80391579e029181af7c3d926442954cf68b4f4bde98ad87b8123f7e6d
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
