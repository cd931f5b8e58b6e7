# rowsight navigate configuration (rowsight navigate --sim --config FILE): every key and its default.
# navigator: the stages and their settings (rowsight.nav.navigator.NavigatorConfig; *_config keys take
#   the stage's own config keys); unicycle: the simulated robot (rowsight.nav.unicycle.UnicycleConfig);
# run: the closed loop (rowsight.apps.navigate_config.NavRunConfig); corridor: simulator overrides
#   (rowsight.sim.corridor.CorridorConfig keys, e.g. row_spacing_m: 0.76).
# Regenerate with: python -m rowsight.apps.navigate_config > src/rowsight/configs/navigate.yaml
navigator:
  detector: corridor
  detector_config: null
  controller: pure-pursuit
  controller_config: null
  filter: null
  use_vo: true
  vo_config: null
  obstruction: segnet
  obstruction_every: 2
  obstruction_config: null
  blocked_frames: 2
  leaf_hold_s: 2.5
  leaf_speed_mps: 0.3
  coast_m: 0.8
  stop_at_exit: true
unicycle:
  track_width_m: 0.54
  max_speed_mps: 1.2
  max_reverse_mps: 0.3
  max_yaw_rate_radps: 1.5
  max_wheel_speed_mps: 1.5
  max_accel_mps2: 1.0
  max_yaw_accel_radps2: 4.0
  speed_noise_frac: 0.05
  yaw_rate_noise_radps: 0.05
  yaw_rate_bias_radps: 0.02
  substep_s: 0.02
  seed: 0
run:
  dt_s: 0.1
  start_in_row: true
  lateral_limit_m: 0.2
  stuck_after_s: 3.0
  vibration_deg: 0.5
  width_px: 640
  max_steps: 200000
corridor: {}
