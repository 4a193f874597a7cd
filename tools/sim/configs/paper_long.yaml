# The paper scenario driven for 10 laps (~10 min of robot time): shows the long-run ANEES drift.
#   build/bin/dvslam-sim --scenario paper --runs 50 --config tools/sim/configs/paper_long.yaml --out out/sim/paper-long
scenario:
  laps: 10
