# rowsight fertilize configuration (rowsight fertilize SOURCE --config FILE): every key and its default.
# characterizer: detection and characterisation through the tilted camera
#   (rowsight.detect.characterize.CharacterizerConfig); fertilize: the arm, the cone path, the dose, the
#   need rule (rowsight.act.fertilize.FertilizeConfig); map: one id per plant across stops
#   (rowsight.track.metric_map.PlantMapConfig); run: the app (rowsight.apps.fertilize_config).
# Regenerate with: python -m rowsight.apps.fertilize_config > src/rowsight/configs/fertilize.yaml
characterizer:
  work_scale: 0.5
  ndvi_level_range: [0.25, 0.55]
  ndvi_low_level: 0.25
  chroma_k: 4.0
  chroma_min_distance: 9.0
  open_px: 3
  core_open_m: 0.025
  depth_edge_m: 0.0
  close_px: 5
  max_hole_m2: 0.0025
  min_plant_spacing_m: 0.15
  neck_ratio: 0.8
  min_crop_radius_m: 0.045
  species_threshold: 0.0
  species_scale: 4.0
  angular_bins: 72
  max_tip_ratio: 1.25
  edge_offset_px: 0.5
  edge_height_ratio: 0.15
  edge_height_ratio_sd: 0.1
  topview_cell_m: 0.01
  topview_close_m: 0.015
  topview_fill_steps: 2
  topview_height_neck_ratio: 0.9
  topview_core_height_m: 0.02
  topview_height_sigma_m: 0.01
  topview_peak_window_m: 0.03
  topview_core_min_peak_m: 0.045
  topview_border_unknown: true
  drop_border_plants: true
  border_at_full_resolution: true
  border_margin_px: 0
  border_trim: true
  occ_reach_px: 2
  occ_depth_m: 0.02
  occ_gain: 0.0
  occ_sd: 0.5
  min_clear_share: 0.5
  centre_passes: 2
  radius_weights: [0.188, 0.112, 0.736]
  tip_drop: 0.25
  radius_sd_scale: 1.15
  radius_sd_floor_m: 0.001
  radius_model: shipped
fertilize:
  order: paper
  radial_clearance_m: 0.03
  vertical_clearance_m: 0.05
  clearance_m: 0.02
  tool_body_m: 0.1
  samples_per_circle: 36
  dose_ml_per_m2: 200.0
  min_dose_ml: 0.5
  max_dose_ml: 100.0
  flow_ml_per_s: 2.0
  min_flow_ml_per_s: 0.5
  valve_latency_s: 0.05
  travel_clearance_m: 0.1
  transit_samples: 8
  need: threshold
  ndvi_threshold: 0.69
  ndvi_percentile: 20.0
map:
  gate_radius_fraction: 0.5
  min_gate_m: 0.03
  min_sd_m: 0.002
run:
  ndvi_source: auto
  min_plants_to_register: 6
  canopy_top_without_depth_m: null
  reach_margin_m: 0.0
