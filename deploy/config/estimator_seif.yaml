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
  # PR's sparsification (the library default) with A = 15 and no per-observation refinement (the
  # library: 30 and coordinate) for the per-frame cost, as before issue 18. The ESEIF (a relocalization
  # nearly every frame with 20 observations) drifted to 0.31 m RMSE in the demo (PR: 0.044 m).
  # landmark_noise: false (the library default is true since issue 18: it is what makes the offline SEIF
  # consistent, two laps ANEES 8.95): live, with loop closures reinserting landmarks, its fill-in made the
  # SEIF fall behind the stream (demo: latency p50 15.3 s, 761 of 1552 poses, 147 s of CPU).
  filter_options: {landmark_noise: false, pose_covariance: blanket, archiving: true, sparsification: pr, max_active: 15, refine: none}
  pipeline: {max_observations: 20, max_new_landmarks: 4, max_active_landmarks: 300}
  # The map at shutdown, beside the checkpoints: <state dir>/<instance>.map (dvslam-map info FILE).
  map: {save_on_exit: true}
