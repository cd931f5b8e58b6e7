# rowsight weeding configuration (rowsight weed SCENE --config FILE): every key and its default.
# detector: the RGB-D plant detector (rowsight.detect.rgbd.RGBDDetectorConfig); its crop defaults to
# the scene's. gantry: the gantry, gripper, bins and timing (rowsight.act.weeding.GantryConfig).
# Regenerate with: python -m rowsight.apps.weeding_config > src/rowsight/configs/weeding.yaml
detector:
  crop: lettuce
  segmentation: hsv
  index: exg_rgb
  hsv:
    mode: estimated
    h_min: 0.15
    h_max: 0.5
    s_min: 0.3655
    s_max: 1.0
    v_min: 0.312
    v_max: 1.0
    s_min_coeffs: [0.35076, 0.0069835, -0.00030128, 2.8079e-06]
    v_min_coeffs: [0.23389, 0.00044066, 0.00018972, -1.9697e-06]
    exposure_coeffs: [12.153, 2.6789]
    open_m: 0.0045
    close_m: 0.015
    min_area_m2: 2.0e-05
    merge_distance_frac: 0.1
    merge_max_distance_m: 0.005
    merge_area_ratio: 0.1
  classifier: auto
  yolo_model: null
  depth_merge: true
  merge:
    max_gap_m: 0.03
    k_sigma: 3.0
    min_height_m: 0.006
    noise_m: null
    raised_close_m: 0.006
    max_raised_soil_frac: 0.3
    elongation_min: 2.5
    base_frac: 0.35
    collinear_deg: 8.0
    base_area_frac: 0.5
    stem_gap_m: 0.06
    piece_area_m2: 0.0006
    piece_gap_m: 0.02
    max_plant_m: 0.16
    shape_links: true
    depth_links: true
  stem_links: true
  row_prior: true
  row_veto_frac: 2.5
  row_rescue_frac: 0.4
  row_rescue_floor: 0.1
  row_phase_frac: 0.25
  row_min_support: 1.5
  row_direction_hint: [1.0, 0.0]
  soil_model: quadratic
  soil_residual_m: 0.008
  height_region_frac: 0.5
  annulus_m: 0.015
  top_quantile: 0.95
  min_depth_points: 5
  threads: 1
gantry:
  workspace_x_m: [0.0, 0.8]
  workspace_y_m: [0.0, 0.8]
  travel_x_m: [-0.1, 0.8]
  travel_y_m: [-0.1, 0.9]
  z_min_m: -0.05
  z_max_m: 0.35
  safe_z_m: 0.1
  carry_margin_m: 0.03
  max_speed_xy_mps: 0.5
  max_speed_z_mps: 0.2
  max_accel_xy_mps2: 1.5
  max_accel_z_mps2: 1.0
  max_jerk_xy_mps3: 15.0
  max_jerk_z_mps3: 10.0
  gripper_close_s: 0.4
  gripper_open_s: 0.3
  gripper_radius_m: 0.02
  min_plant_height_m: 0.015
  min_grasp_above_soil_m: 0.012
  keep_out_margin_m: 0.01
  unknown_crop_height_m: 0.2
  max_refine_m: 0.03
  wrist_capture_s: 0.3
  wrist_camera_offset_m: [0.0, 0.05, 0.1]
  wrist_range_m: [0.07, 0.5]
  approach_clearance_m: 0.02
  bins: side
  custom_bins_xy_m: []
  drop_z_m: null
  home_xyz_m: [0.0, 0.0, 0.3]
  state_timeout_s: 15.0
  path_sample_s: 0.02
