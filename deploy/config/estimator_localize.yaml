# estimator in localize mode (issue 20): starts in a saved map without an initial pose, relocalizes
# from the features (descriptor matching + stereo PnP against the map), then tracks with the map held
# fixed, publishing rt/dvslam/loc/{pose,map,diagnostics} in the map's frame. The diagnostics carry the
# tracking state (initializing | tracking | lost | relocalized) and its reason; the status topic says
# the same (degraded while lost) and counts tracking.relocalized / tracking.lost.
# The map: the demo's EKF map (`./dvslam demo` writes out/demo/state/ekf.map); relative paths are
# resolved against this file's folder. A map that cannot be read is reported (map.load_failed.<kind>)
# and the estimator maps from scratch instead. `mode: extend` makes it a mapping session that starts in
# the map and adds to it (with map.save_on_exit: the next session's map).
service: {name: estimator-loc}
estimator:
  filter: ekf          # the filter used if the map cannot be loaded (mapping from scratch)
  instance: loc
  initial_pose_from_ground_truth: true   # only for mapping from scratch; localize starts without a pose
  map_every: 20        # the (fixed) map is republished every 20 frames for viewers
  common: {gate_known_ids: true}
  map: {load: ../../out/demo/state/ekf.map, mode: localize}
