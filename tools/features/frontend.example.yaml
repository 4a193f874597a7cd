# StereoFrontendOptions (common/vision/include/dvslam/vision/frontend.hpp) with every key at its default.
# Use with: dvslam-features stereo|frontend --config this.yaml. Unknown keys are errors.
camera_id: stereo
keep_unmatched: true      # publish left features without a stereo point (bearing only)
track: true
surf:                     # Bay et al. 2008 constants; see surf.hpp
  hessian_threshold: 20.0 # det of the L²-normalized box Hessian, 0..255 intensities
  octaves: 4
  intervals: 4
  initial_step: 1
  max_features: 1000      # strongest, spread over grid_cols × grid_rows; 0 = all
  grid_cols: 8
  grid_rows: 6
  upright: true           # U-SURF
  # The front-end's defaults differ from SurfOptions' here (see frontend_surf_defaults in frontend.hpp):
  fine_layer: false        # true: also search L = 9 (s = 1.2)
  descriptor: bay          # bay (the paper's) | msurf (Agrawal 2008 / OpenSURF)
  subpixel_descriptor: false  # true: U-SURF Haar wavelets at exact sub-pixel positions and sizes
  interpolation_moves: 0   # re-centre the quadratic fit up to this many times (0 = drop, as the paper)
  upsample: 1.0            # detect on the image enlarged this much (SurfOptions' default 1.5; 1 = off)
  threads: 1
stereo:
  row_band_px: 1.5
  min_disparity: 1.0
  max_disparity: 160.0
  ratio: 0.8
  max_distance: 0.6
  max_scale_ratio: 1.5
  check_laplacian: true
  left_right_check: true
  subpixel: patch         # patch | keypoint
  patch_radius: 5
  patch_search: 2
  min_zncc: 0.7
  require_refinement: true
triangulation:            # ALGORITHMS.md §3.2
  pixel_sigma: 0.5
  min_disparity: 1.0
  max_range: 40.0
tracker:                  # §6, §8
  search_radius_px: 12.0
  search_radius_ray_px: 24.0
  ratio: 0.8
  max_distance: 0.5
  max_scale_ratio: 2.0
  check_laplacian: true
  max_missed_frames: 2
  dynamic_enabled: true
  dynamic_chi2_gate: 9.21
  dynamic_window: 5
  dynamic_min_votes: 3
  pixel_sigma: 0.7
  motion_sigma_m: 0.02
  motion_sigma_rad: 0.005
  ego_motion_ransac: true
  ego_ransac_px: 2.0
  ego_min_inliers: 15
  ego_max_deviation_m: 0.5
  ego_max_deviation_rad: 0.2
  refined_motion_sigma_m: 0.005
  refined_motion_sigma_rad: 0.001
rectify:
  alpha: 0.0
