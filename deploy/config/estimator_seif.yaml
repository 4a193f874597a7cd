# estimator: seif on the live streams, publishing rt/dvslam/seif/{pose,map,diagnostics}.
service: {name: estimator-seif}
estimator:
  filter: seif
  instance: seif
  initial_pose_from_ground_truth: true   # evaluation convention: start at the true initial pose
  map_every: 100   # an exact map recovery per publication (conjugate gradients: seif exact_cg_min_dim)
  # Tracks from a real front-end contain wrong associations: gate known-id updates with the χ² test
  # (the paper's oracle-id simulation does not need it).
  common: {gate_known_ids: true}
  # The pose covariance is published every frame: its exact recovery is a sparse Cholesky of the whole
  # Ω (grows with the map: 84 ms per step after 60 s on the default world); the Markov-blanket one is
  # constant time but optimistic (ANEES ~1200 vs the exact's). With 20 observations and 4 new
  # landmarks per frame the step stays at 0.85 ms (dvslam-sim --world office_loop --seconds 60).
  # archiving: landmarks that leave the pipeline's window (300 here) are marginalized out of (Ω, ξ) and
  # archived like the covariance filters' (fused with duplicates on repeated routes), so the SEIF's memory
  # stops growing with the laps (bench/bench_soak.sh); off, it keeps every landmark.
  # PR's sparsification with A = 15 and no per-observation refinement, as before issue 18: with the
  # ESEIF default (a relocalization nearly every frame with 20 observations and max_active 20) the live
  # demo's SEIF drifted to 0.31 m RMSE (PR: under 0.15 m). The ESEIF wins on the paper's simulation
  # (README "Covariances and consistency"); on the visual stream it needs a larger active set, not
  # measured yet.
  filter_options: {pose_covariance: blanket, archiving: true, sparsification: pr, max_active: 15, refine: none}
  pipeline: {max_observations: 20, max_new_landmarks: 4, max_active_landmarks: 300}
