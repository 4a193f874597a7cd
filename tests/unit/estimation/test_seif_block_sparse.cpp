#include <gtest/gtest.h>

#include <random>

#include "dvslam/estimation/block_sparse.hpp"

using dvslam::estimation::BlockSparseInformation;

namespace {

// A random structure: a few landmarks, random links and pose links.
BlockSparseInformation<3> random_information(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  BlockSparseInformation<3> B;
  for (int i = 0; i < 7; ++i) B.add_landmark();
  B.pose() = Eigen::Matrix3d::Random() + 10 * Eigen::Matrix3d::Identity();
  B.pose() = (0.5 * (B.pose() + B.pose().transpose())).eval();
  for (std::uint32_t i = 0; i < 7; ++i) {
    Eigen::Matrix3d D = Eigen::Matrix3d::Random();
    const Eigen::Matrix3d S = D * D.transpose() + 5 * Eigen::Matrix3d::Identity();
    B.diag(i) = 0.5 * (S + S.transpose());  // exactly symmetric
  }
  for (int k = 0; k < 12; ++k) {
    const auto i = static_cast<std::uint32_t>(rng() % 7), j = static_cast<std::uint32_t>(rng() % 7);
    if (i != j) B.add_link(i, j, Eigen::Matrix3d::Random());
  }
  for (std::uint32_t i : {5u, 1u, 3u}) B.pose_link(B.link_pose(i)) = Eigen::Matrix3d::Random();
  return B;
}

}  // namespace

TEST(BlockSparseInformation, LinksAreStoredSymmetrically) {
  const auto B = random_information(1);
  const Eigen::MatrixXd M = B.to_dense();
  EXPECT_EQ(M, M.transpose());
  for (std::uint32_t i = 0; i < 7; ++i)
    for (std::size_t k = 0; k < B.degree(i); ++k) {
      const std::uint32_t j = B.neighbor(i, k);
      ASSERT_NE(B.find(j, i), nullptr);
      EXPECT_EQ(*B.find(j, i), B.link(i, k).transpose());
    }
  EXPECT_EQ(B.find(0, 0), nullptr);
}

TEST(BlockSparseInformation, PoseLinksKeepTheirOrderWhenOneIsRemoved) {
  auto B = random_information(2);
  ASSERT_EQ(B.num_pose_links(), 3u);
  B.unlink_pose(5);
  ASSERT_EQ(B.num_pose_links(), 2u);
  EXPECT_EQ(B.pose_link_landmark(0), 1u);
  EXPECT_EQ(B.pose_link_landmark(1), 3u);
  EXPECT_EQ(B.pose_slot(3), 1u);
  EXPECT_FALSE(B.linked_to_pose(5));
  EXPECT_EQ(B.to_dense().block(0, 3 + 3 * 5, 3, 3), Eigen::Matrix3d::Zero());
}

TEST(BlockSparseInformation, TripletsRoundTripExactly) {
  const auto B = random_information(3);
  BlockSparseInformation<3> C;
  ASSERT_TRUE(C.from_triplets(7, B.triplets()));
  EXPECT_EQ(C.to_dense(), B.to_dense());
  for (std::uint32_t i = 0; i < 7; ++i) {
    ASSERT_EQ(C.degree(i), B.degree(i));
    for (std::size_t k = 0; k < B.degree(i); ++k) EXPECT_EQ(C.neighbor(i, k), B.neighbor(i, k));
  }
  for (std::size_t s = 0; s < B.num_pose_links(); ++s) EXPECT_EQ(C.pose_link_landmark(s), B.pose_link_landmark(s));
  // Outside the state, or a link without its mirror: rejected.
  auto t = B.triplets();
  t.emplace_back(3, 3 + 3 * 7, 1.0);
  EXPECT_FALSE(C.from_triplets(7, t));
  EXPECT_EQ(C.num_landmarks(), 0u);
  t = B.triplets();
  t.emplace_back(3 + 3 * 0, 3 + 3 * 6, 1.0);
  const bool linked = B.find(0, 6) != nullptr;
  EXPECT_EQ(C.from_triplets(7, t), linked);
}

TEST(BlockSparseInformation, SparseExportsMatchTheDenseMatrix) {
  const auto B = random_information(4);
  const Eigen::MatrixXd M = B.to_dense();
  EXPECT_EQ(Eigen::MatrixXd(B.to_sparse()), M);
  const Eigen::MatrixXd L = Eigen::MatrixXd(B.to_sparse_lower());
  EXPECT_EQ(L, Eigen::MatrixXd(M.triangularView<Eigen::Lower>()));
  EXPECT_TRUE(B.to_sparse_lower().isCompressed());
}

TEST(BlockSparseInformation, RowProductsUseOnlyTheRowNonZeros) {
  const auto B = random_information(5);
  const Eigen::MatrixXd M = B.to_dense();
  std::vector<Eigen::Vector3d> mu(7);
  Eigen::VectorXd x(24);
  const Eigen::Vector3d mu_r(0.3, -0.2, 0.1);
  x.head<3>() = mu_r;
  for (int i = 0; i < 7; ++i) {
    mu[i] = Eigen::Vector3d::Random();
    x.segment<3>(3 + 3 * i) = mu[i];
  }
  for (std::uint32_t i = 0; i < 7; ++i) {
    const Eigen::Vector3d expect = M.middleRows(3 + 3 * i, 3) * x - M.block(3 + 3 * i, 3 + 3 * i, 3, 3) * mu[i];
    EXPECT_LT((B.off_diagonal_product(i, mu_r, mu) - expect).norm(), 1e-12);
  }
  const Eigen::Vector3d expect_r = M.topRows(3) * x - M.topLeftCorner<3, 3>() * mu_r;
  EXPECT_LT((B.pose_off_diagonal_product(mu) - expect_r).norm(), 1e-12);
}

TEST(BlockSparseInformation, MultiplyIsTheDenseProduct) {
  for (unsigned seed : {6u, 7u}) {
    const auto B = random_information(seed);
    const Eigen::MatrixXd M = B.to_dense();
    const Eigen::VectorXd x = Eigen::VectorXd::Random(24);
    Eigen::VectorXd y;
    B.multiply(x, y);
    ASSERT_EQ(y.size(), 24);
    EXPECT_LT((y - M * x).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(BlockSparseInformation, RemovingLandmarksDropsTheirRowsAndKeepsTheRestConsistent) {
  auto B = random_information(4);
  const Eigen::MatrixXd M0 = B.to_dense();
  // Landmarks 0, 2 and 6 go (none is linked to the pose: 5, 1, 3 are).
  std::vector<bool> drop(7, false);
  drop[0] = drop[2] = drop[6] = true;
  const auto to = B.remove_landmarks(drop);
  const std::vector<std::uint32_t> expected{B.kNone, 0, B.kNone, 1, 2, 3, B.kNone};
  EXPECT_EQ(to, expected);
  ASSERT_EQ(B.num_landmarks(), 4u);
  // The dense matrix is M0 without the dropped rows and columns.
  std::vector<Eigen::Index> keep{0, 1, 2};
  for (int i : {1, 3, 4, 5})
    for (int r = 0; r < 3; ++r) keep.push_back(3 + 3 * i + r);
  Eigen::MatrixXd ref(15, 15);
  for (Eigen::Index a = 0; a < 15; ++a)
    for (Eigen::Index b = 0; b < 15; ++b) ref(a, b) = M0(keep[a], keep[b]);
  EXPECT_EQ(B.to_dense(), ref);
  // Pose links renumbered (5 → 3, 1 → 0, 3 → 1), in their order.
  ASSERT_EQ(B.num_pose_links(), 3u);
  EXPECT_EQ(B.pose_link_landmark(0), 3u);
  EXPECT_EQ(B.pose_link_landmark(1), 0u);
  EXPECT_EQ(B.pose_link_landmark(2), 1u);
  // The mirrors were rebuilt: updates through either direction land on both, and the structure
  // round-trips through triplets (from_triplets checks every mirror).
  for (std::uint32_t i = 0; i < 4; ++i)
    for (std::uint32_t j = i + 1; j < 4; ++j) B.add_link(i, j, Eigen::Matrix3d::Constant(0.01 * (i + 1) * (j + 2)));
  const Eigen::MatrixXd M1 = B.to_dense();
  EXPECT_EQ(M1, M1.transpose());
  for (std::uint32_t i = 0; i < 4; ++i)
    for (std::size_t k = 0; k < B.degree(i); ++k) ASSERT_EQ(*B.find(B.neighbor(i, k), i), B.link(i, k).transpose());
  BlockSparseInformation<3> C;
  ASSERT_TRUE(C.from_triplets(4, B.triplets()));
  EXPECT_EQ(C.to_dense(), M1);
  // A landmark linked to the pose cannot be dropped (it must be marginalized first).
  std::vector<bool> bad(4, false);
  bad[3] = true;
  EXPECT_THROW(B.remove_landmarks(bad), std::logic_error);
}
