# camera_capture for the soak benchmark (deploy/soak.yaml, bench/bench_soak.sh): camera_synthetic.yaml
# driven for 12 laps (≈ 15 min) instead of the world's two; the soak stops it with --duration.
service: {name: camera}
camera_capture:
  source: synthetic
  world: office_loop
  laps: 12
  rate: 1.0            # real time
  pace: realtime
