# Frozen from config 'multiroom' (digest 16e417b9e57a) by `simscenes export-scene`.
name: multiroom-frozen
seed: 104
scene:
  kind: mesh
  mesh:
    path: ../../assets/simscenes-bench-v1/multiroom/scene.glb
    sha256: 8b0301027948f91877cbfd491494f1c192a2498c7bbcef599d817cf9b0650205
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
    - ../../assets/simscenes-bench-v1/multiroom/trajectories/train/seq-00.tum
    - ../../assets/simscenes-bench-v1/multiroom/trajectories/train/seq-01.tum
    - ../../assets/simscenes-bench-v1/multiroom/trajectories/train/seq-02.tum
    - ../../assets/simscenes-bench-v1/multiroom/trajectories/train/seq-03.tum
    test:
    - ../../assets/simscenes-bench-v1/multiroom/trajectories/test/seq-00.tum
    - ../../assets/simscenes-bench-v1/multiroom/trajectories/test/seq-01.tum
    train_sha256:
    - d1fc19a802b8d2fb5dff0be2e3dfdc7520f79046620400c1ee618add69404579
    - 0360607bfc96b403a1616cf9d0be6e02cce2c41785ada969d7e5057887cf66c7
    - c7e743615d5d831595ae3e44a88ab7855967c64094629a002b2049bbcab29cb9
    - 63cf177c03845d4003876f900535752b9e61372c3198c91bfe1de3f476f1b905
    test_sha256:
    - e9a1844ca6c37772071d054ec41201574df6c3d3bf208414247094196134b3a8
    - 8a199b08898b432a7fea23dcbe8d0caac1ff2ee4923b84b9b12585ef2f988f08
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
