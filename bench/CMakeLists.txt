# Benchmarks: google-benchmark binaries or JSON-printing tools; run by bench/run_all.sh.
