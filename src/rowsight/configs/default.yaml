# rowsight default configuration: every component's keys and defaults.
# Copy the parts you want to change into your own file and pass it with --config.
# tests/core/test_shipped_config.py keeps this file, the config dataclasses and the constructors
# in step (regenerate with: python -m rowsight.apps.settings > src/rowsight/configs/default.yaml).
detector:
  crops:
    vegetation:
      index: exg_rgb
      threshold_method: min_error
      fixed_threshold: null
      index_floor: null
      blur_sigma_px: 1.0
      hsv_h_range: [0.14, 0.5]
      hsv_s_range: [0.3, 1.0]
      hsv_v_range: [0.25, 1.0]
      hsv_s_min_coeffs: [0.3, 0.0, 0.0, 0.0]
      hsv_v_min_coeffs: [0.25, 0.0, 0.0, 0.0]
      illuminance_lux: null
      speck_area_px: 32.0
      open_kernel_px: 3
      close_kernel_px: 5
      min_area_px: 64.0
      max_area_px: null
      merge_distance_frac: 0.05
      merge_max_distance_px: null
      merge_area_ratio: 0.1
      split_touching: false
      split_neck_ratio: 0.3
      split_min_peak_frac: 1.0
      split_min_peak_px: 4.0
      split_min_distance_frac: 1.0
      scale: 0.5
      box_threshold: otsu
      return_masks: false
    min_crop_diameter_m: 0.03
    relative_min: 0.55
    max_crop_diameter_m: null
  onnx:
    model: null
    names: null
    input_size: null
    conf_threshold: null
    iou_threshold: null
    max_detections: 300
    threads: 1
    crop: null
    return_masks: false
    agnostic_nms: null
    crop_classifier: auto
    row_prior: false
  vegetation:
    index: exg_rgb
    threshold_method: min_error
    fixed_threshold: null
    index_floor: null
    blur_sigma_px: 1.0
    hsv_h_range: [0.14, 0.5]
    hsv_s_range: [0.3, 1.0]
    hsv_v_range: [0.25, 1.0]
    hsv_s_min_coeffs: [0.3, 0.0, 0.0, 0.0]
    hsv_v_min_coeffs: [0.25, 0.0, 0.0, 0.0]
    illuminance_lux: null
    speck_area_px: 32.0
    open_kernel_px: 3
    close_kernel_px: 5
    min_area_px: 64.0
    max_area_px: null
    merge_distance_frac: 0.05
    merge_max_distance_px: null
    merge_area_ratio: 0.1
    split_touching: false
    split_neck_ratio: 0.3
    split_min_peak_frac: 1.0
    split_min_peak_px: 4.0
    split_min_distance_frac: 1.0
    scale: 0.5
    box_threshold: otsu
    return_masks: false
tracker:
  fieldmap:
    motion:
      use_images: true
      frame_rate_hz: 30.0
      vo_weight: 0.7
      max_speed_mps: 3.0
      max_accel_mps2: 3.0
      max_yaw_rate_rad_s: 1.5
    association:
      gate_m: 0.05
      max_gate_m: 0.12
      gate_spacing_fraction: 0.35
      border_margin_px: 8.0
      position_window: 40
      coarse_sigma_m: 0.03
      relocalize_sigma_m: 0.06
      relocalize_tol_m: 0.02
      global_search_sigma_m: 0.3
      min_inlier_fraction: 0.5
    lifecycle:
      min_hits: 2
      max_tentative_misses: 3
      min_separation_m: 0.07
      fragment_overlap: 0.5
      lost_patience_frames: 45
    report:
      refine_boxes: true
      offset_smoothing: 0.25
      size_smoothing: 0.1
      border_blend: 1.0
      fill_missing: true
      max_fill_frames: 8
      min_detection_ratio: 0.6
      min_visibility: 0.25
  lettucetrack:
    num_lanes: 2
    image_size: [810, 1080]
    c1: 0.01
    c2: 0.01
    cw: 1.0
    ch: 1.0
    new_id_threshold: 0.2
    missing_feature_cost: 0.5
    id_window_below: 16
    id_window_above: 4
    iou_threshold: 0.3
    max_age: 3
    min_hits: 3
    feature_momentum: 0.1
    border_margin_px: 2.0
    min_speed_px: 1.0
  sort:
    max_age: 1
    min_hits: 3
    iou_threshold: 0.3
simulator:
  topdown:
    width_px: 810
    height_px: 1080
    camera_height_m: 1.5
    fx_px: 1280.0
    camera_forward_offset_m: 0.0
    frame_rate_hz: 30.0
    speed_range_mps: [0.35, 0.45]
    lateral_drift_m: 0.02
    heading_wobble_rad: 0.008
    crop: lettuce
    growth_stage: 3.0
    growth_variation: 0.4
    plant_size_scale: 1.0
    leaf_count_scale: 1.0
    leaf_width_scale: 1.0
    leaf_hue_shift_deg: 0.0
    leaf_saturation_scale: 1.0
    leaf_value_scale: 1.0
    rows_per_bed: 2
    beds: 1
    row_spacing_m: 0.3
    bed_spacing_m: 1.5
    plant_spacing_m: [0.3, 0.35]
    position_jitter_m: 0.015
    missing_rate: 0.05
    weed_density_per_m2: 5.0
    residue_density_per_m2: 0.0
    soil_dry_bgr: null
    soil_moist_bgr: null
    soil_moisture: null
    soil_clod_size_m: null
    soil_clod_relief: null
    soil_grain: null
    stone_density_per_m2: null
    stone_size_scale: 1.0
    soil_ridges: 0.0
    sun_azimuth_rad: null
    illumination_variation: 0.12
    shadow_strength: 0.45
    robot_shadow: true
    cloud_shadows: 0.2
    overexposure: 0.5
    overexposure_fraction: 0.08
    vignetting: 0.15
    exposure_time_s: 0.005
    noise_sigma: 2.0
    plant_shadow_strength: 0.35
    white_balance_spread: 0.025
    odometry_scale_error: 0.01
    odometry_distance_noise: 0.02
    odometry_yaw_noise_rad_per_sqrt_m: 0.005
planner:
  spray:
    kind: spray
    margin_m: 0.01
    min_overlap_m: 0.005
    lookahead_s: 1.0
    resolution_s: 0.002
    min_speed_mps: 0.05
    restart_distance_m: 0.01
    speed_window_s: 0.25
    accel_horizon_s: 0.2
    resume_gap_m: 0.001
    default_radius_m: 0.05
    memory_m: 10.0
    treat_once: true
driver:
  gpio:
    pins: null
    active_high: true
    pin_factory: null
  serial:
    port: /dev/ttyUSB0
    channels: null
    baudrate: 9600
    timeout_s: 0.05
    expect_echo: true
  simulated:
    nozzles: [0, 1, 2, 3]
    fail_at: []
    timeout_at: []
    fault_probability: 0.0
    timeout_probability: 0.0
    seed: 0
    open_latency_s: 0.0
    close_latency_s: 0.0
    jitter_s: 0.0
