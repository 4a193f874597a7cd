# SVSF / ASVSF with the covariance-weighted pseudo-inverse H⁺_P = P Hᵀ (H P Hᵀ)⁻¹ (ALGORITHMS.md §5.2
# option `pinv: covariance`) instead of the default Moore–Penrose H⁺ = Hᵀ (H Hᵀ)⁻¹.
#   build/bin/dvslam-sim --scenario paper --runs 50 --config tools/sim/configs/pinv_covariance.yaml --out out/sim/paper-pinv-cov
svsf:
  pinv: covariance
asvsf:
  pinv: covariance
