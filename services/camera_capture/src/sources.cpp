// Image sources of camera_capture.
#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "dvslam/camera_capture/camera_capture.hpp"
#include "dvslam/datasets/euroc.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/sim/renderer.hpp"
#include "dvslam/sim/trajectory.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/vision/ground_plane.hpp"

namespace dvslam::camera_capture {
namespace fs = std::filesystem;

void Options::load(core::ConfigNode& n) {
  n.get_enum("source", source, kSourceNames);
  n.get("world", world);
  n.get("laps", laps, core::Range{0, 1000});
  n.get("seconds", seconds, core::Range{0, 1e7});
  n.get("moving_objects", moving_objects);
  n.get("noise_sigma", noise_sigma, core::Range{0, 100});
  n.get("frame_rate", frame_rate, core::Range{0, 1000});
  n.get("path", path);
  n.get("right_path", right_path);
  n.get("calibration", calibration);
  n.get("device", device, core::Range{0, 255});
  n.get_enum("layout", layout, {{"mono", Layout::kMono}, {"side_by_side", Layout::kSideBySide}});
  n.get("rate", rate, core::Range{0.01, 1000});
  n.get_enum("pace", pace, {{"realtime", Pace::kRealtime}, {"consumer", Pace::kConsumer}});
  n.get("start_delay_s", start_delay_s, core::Range{0, 3600});
  n.get("consumer_timeout_s", consumer_timeout_s, core::Range{0.01, 600});
  n.get("publish_ground_truth", publish_ground_truth);
  n.get_enum("extrinsics", extrinsics, {{"ground", Extrinsics::kGround}, {"calibration", Extrinsics::kCalibration}});
  const std::string name = core::enum_name(kSourceNames, source);
  const bool needs_path = source == Source::kEuroc || source == Source::kKitti || source == Source::kFolder || source == Source::kVideo;
  if (needs_path && path.empty()) n.fail("path", "source '" + name + "' needs a path");
  if ((source == Source::kFolder || source == Source::kVideo || source == Source::kV4l2) && calibration.empty())
    n.fail("calibration", "source '" + name + "' needs a calibration file");
}

namespace {

core::PoseWithCovarianceStamped gt_message(core::TimeNs t, const core::Isometry3& T) {
  core::PoseWithCovarianceStamped m;
  m.header = {t, "map"};
  m.position = T.translation();
  m.orientation = Eigen::Quaterniond(T.linear());
  return m;  // zero covariance: ground truth
}

class SyntheticSource final : public Source {
 public:
  SyntheticSource(const Options& opt, service::Context& ctx) {
    sim::WorldOverrides ov;
    ov.moving_objects = opt.moving_objects;
    if (opt.laps > 0) ov.laps = opt.laps;
    if (opt.frame_rate > 0) ov.camera_rate_hz = opt.frame_rate;
    world_ = sim::World::load(opt.world, ov);
    sim::RenderOptions ro;
    ro.noise_sigma = opt.noise_sigma;
    renderer_ = std::make_unique<sim::StereoRenderer>(world_, ro);
    core::TimeNs end = world_->trajectory().duration_ns();
    if (opt.seconds > 0) end = std::min(end, core::from_seconds(opt.seconds));
    times_ = sim::frame_times(0, end, world_->camera_rate_hz());
    const auto& rig = world_->rig();
    calib_ = vision::rectified_calibration(rig, "world:" + world_->name());
    ctx.log->info("synthetic world '{}': {} frames at {} Hz over {:.1f} s ({} laps), {}x{} stereo, baseline {} m", world_->name(),
                  times_.size(), world_->camera_rate_hz(), core::to_seconds(end), world_->trajectory().laps(), rig.left.width,
                  rig.left.height, rig.baseline);
  }
  std::optional<Capture> next() override {
    if (i_ >= times_.size()) return std::nullopt;
    const auto frame = renderer_->render(times_[i_++]);
    Capture c;
    c.stamp_ns = frame.t_ns;
    c.left = frame.left;
    c.right = frame.right;
    c.ground_truth = gt_message(frame.t_ns, frame.T_W_B);
    return c;
  }
  std::optional<core::TimeNs> next_relative_time() const override {
    if (i_ >= times_.size()) return std::nullopt;
    return times_[i_] - times_.front();
  }
  const vision::StereoCalibration& calibration() const override { return calib_; }
  std::optional<core::Isometry3> mounting() const override { return world_->rig().T_B_C; }

 private:
  std::shared_ptr<const sim::World> world_;
  std::unique_ptr<sim::StereoRenderer> renderer_;
  std::vector<core::TimeNs> times_;
  std::size_t i_{0};
  vision::StereoCalibration calib_;
};

class EurocSource final : public Source {
 public:
  EurocSource(const Options& opt, service::Context& ctx) : seq_(open(opt.path)) {
    auto c = datasets::read_euroc_stereo(opt.calibration.empty() ? opt.path : opt.calibration);
    if (!c) throw std::runtime_error("euroc calibration: " + c.error().detail);
    calib_ = *c;
    gt_ = seq_.ground_truth_poses();
    end_ = opt.seconds > 0 ? core::from_seconds(opt.seconds) : std::numeric_limits<core::TimeNs>::max();
    ctx.log->info("EuRoC {}: {} stereo frames{}", opt.path, seq_.stereo_frames().size(), gt_.empty() ? "" : " with ground truth");
  }
  std::optional<Capture> next() override {
    const auto& frames = seq_.stereo_frames();
    while (i_ < frames.size()) {
      const auto& f = frames[i_++];
      if (f.t_ns - frames.front().t_ns > end_) return std::nullopt;
      auto pair = seq_.load_stereo(i_ - 1);
      if (!pair) {
        core::logger("camera_capture")->warn("skipping EuRoC frame {}: {}", f.t_ns, pair.error().detail);
        continue;
      }
      Capture c;
      c.stamp_ns = f.t_ns;
      c.left = pair->first;
      c.right = pair->second;
      if (auto T = datasets::interpolate_pose(gt_, f.t_ns)) c.ground_truth = gt_message(f.t_ns, *T);
      return c;
    }
    return std::nullopt;
  }
  std::optional<core::TimeNs> next_relative_time() const override {
    const auto& frames = seq_.stereo_frames();
    if (i_ >= frames.size()) return std::nullopt;
    return frames[i_].t_ns - frames.front().t_ns;
  }
  const vision::StereoCalibration& calibration() const override { return calib_; }
  /// The calibration's body frame (sensor.yaml T_BS: the camera in the MAV's IMU frame).
  std::optional<core::Isometry3> mounting() const override { return calib_.T_B_L; }

 private:
  static datasets::EurocSequence open(const std::string& path) {
    auto s = datasets::EurocSequence::open(path);
    if (!s) throw std::runtime_error("cannot open EuRoC sequence '" + path + "': " + s.error().detail);
    return std::move(s).value();
  }
  datasets::EurocSequence seq_;
  vision::StereoCalibration calib_;
  std::vector<datasets::StampedPose> gt_;
  std::size_t i_{0};
  core::TimeNs end_{0};
};

/// KITTI odometry or raw layout (datasets::KittiSequence): rectified pairs at the sequence's stamps,
/// the mounting from the ground plane of the first pair (or the raw calibration), and the ground
/// truth as the robot frame B in W = B at frame 0 (T_W_Bk = T_B_C · T_C0_Ck · T_C_B).
class KittiSource final : public Source {
 public:
  KittiSource(const Options& opt, service::Context& ctx) : seq_(open(opt.path)), counters_(ctx.counters) {
    auto first = seq_.load_stereo(0);
    if (!first) throw std::runtime_error("kitti: " + first.error().detail);
    if (!opt.calibration.empty()) {
      auto c = datasets::load_stereo_calibration(opt.calibration, first->first.cols, first->first.rows);
      if (!c) throw std::runtime_error("kitti calibration: " + c.error().detail);
      calib_ = *c;
    } else {
      const auto& k = seq_.calib();
      calib_.left = calib_.right = k.camera;
      calib_.T_R_L = core::Isometry3::Identity();
      calib_.T_R_L.translation() = Eigen::Vector3d(-k.baseline, 0, 0);
      calib_.rectified = true;
      calib_.source = opt.path;
    }
    std::string how;
    auto T = vision::camera_mounting(calib_, seq_.T_C0_imu(), opt.extrinsics == Options::Extrinsics::kCalibration, first->first, first->second,
                                     vision::GroundPlaneOptions{}, &how);
    if (!T) throw std::runtime_error("kitti " + opt.path + ": no robot frame: " + T.error().detail);
    T_B_C_ = *T;
    calib_.T_B_L = T_B_C_;
    end_ = opt.seconds > 0 ? core::from_seconds(opt.seconds) : std::numeric_limits<core::TimeNs>::max();
    ctx.log->info("KITTI {} ({} layout): {} stereo pairs{}, mounting: {} of frame 0", opt.path, seq_.layout(), seq_.size(),
                  seq_.has_poses() ? " with ground truth" : "", how);
    if (!seq_.missing_frames().empty()) {
      ctx.log->warn("KITTI {}: {} frames have only one of the two images (skipped; first: {})", opt.path, seq_.missing_frames().size(),
                    seq_.missing_frames().front());
      ctx.counters->dropped("missing_image", seq_.missing_frames().size());
    }
  }
  std::optional<Capture> next() override {
    while (i_ < seq_.size()) {
      const std::size_t i = i_++;
      if (seq_.time(i) - seq_.time(0) > end_) return std::nullopt;
      auto pair = seq_.load_stereo(i);
      if (!pair) {
        core::logger("camera_capture")->warn("skipping KITTI frame {}: {}", seq_.index(i), pair.error().detail);
        counters_->rejected("unreadable_image");
        continue;
      }
      Capture c;
      c.stamp_ns = seq_.time(i);
      c.left = pair->first;
      c.right = pair->second;
      if (seq_.has_poses())
        c.ground_truth = gt_message(c.stamp_ns, T_B_C_ * seq_.pose(0).inverse() * seq_.pose(i) * T_B_C_.inverse());
      return c;
    }
    return std::nullopt;
  }
  std::optional<core::TimeNs> next_relative_time() const override {
    if (i_ >= seq_.size()) return std::nullopt;
    return seq_.time(i_) - seq_.time(0);
  }
  const vision::StereoCalibration& calibration() const override { return calib_; }
  std::optional<core::Isometry3> mounting() const override { return T_B_C_; }

 private:
  static datasets::KittiSequence open(const std::string& path) {
    auto s = datasets::KittiSequence::open(path);
    if (!s) throw std::runtime_error("cannot open KITTI sequence '" + path + "': " + s.error().detail);
    return std::move(s).value();
  }
  datasets::KittiSequence seq_;
  std::shared_ptr<transport::ServiceCounters> counters_;
  vision::StereoCalibration calib_;
  core::Isometry3 T_B_C_{core::Isometry3::Identity()};
  std::size_t i_{0};
  core::TimeNs end_{0};
};

std::vector<std::string> image_files(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const auto ext = e.path().extension().string();
    if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".pgm" || ext == ".bmp"))
      out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

cv::Mat to_gray(const cv::Mat& m) {
  if (m.channels() == 1) return m;
  cv::Mat g;
  cv::cvtColor(m, g, m.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return g;
}

class FolderSource final : public Source {
 public:
  FolderSource(const Options& opt, service::Context& ctx) : left_(image_files(opt.path)) {
    if (!opt.right_path.empty()) right_ = image_files(opt.right_path);
    if (left_.empty()) throw std::runtime_error("folder '" + opt.path + "' holds no images");
    if (!right_.empty() && right_.size() != left_.size())
      throw std::runtime_error("left and right folders hold different numbers of images");
    auto c = datasets::load_stereo_calibration(opt.calibration);
    if (!c) throw std::runtime_error("calibration: " + c.error().detail);
    calib_ = *c;
    period_ns_ = core::from_seconds(1.0 / (opt.frame_rate > 0 ? opt.frame_rate : 10.0));
    ctx.log->info("folder {}: {} {} frames at {:.1f} Hz", opt.path, left_.size(), right_.empty() ? "mono" : "stereo",
                  1e9 / static_cast<double>(period_ns_));
  }
  std::optional<Capture> next() override {
    while (i_ < left_.size()) {
      const std::size_t i = i_++;
      Capture c;
      c.stamp_ns = static_cast<core::TimeNs>(i) * period_ns_;
      c.left = cv::imread(left_[i], cv::IMREAD_GRAYSCALE);
      if (!right_.empty()) c.right = cv::imread(right_[i], cv::IMREAD_GRAYSCALE);
      if (c.left.empty() || (!right_.empty() && c.right.empty())) {
        core::logger("camera_capture")->warn("skipping unreadable image {}", left_[i]);
        continue;
      }
      return c;
    }
    return std::nullopt;
  }
  std::optional<core::TimeNs> next_relative_time() const override {
    if (i_ >= left_.size()) return std::nullopt;
    return static_cast<core::TimeNs>(i_) * period_ns_;
  }
  const vision::StereoCalibration& calibration() const override { return calib_; }
  bool stereo() const override { return !right_.empty(); }

 private:
  std::vector<std::string> left_, right_;
  vision::StereoCalibration calib_;
  core::TimeNs period_ns_{100'000'000};
  std::size_t i_{0};
};

/// A video file or a V4L2 device through OpenCV: mono, or a side-by-side stereo frame split in two.
class VideoSource final : public Source {
 public:
  VideoSource(const Options& opt, service::Context& ctx) : live_(opt.source == Options::Source::kV4l2), side_by_side_(opt.layout == Options::Layout::kSideBySide) {
    if (live_) {
      cap_.open(opt.device, cv::CAP_V4L2);
      if (!cap_.isOpened()) throw std::runtime_error("cannot open V4L2 device " + std::to_string(opt.device));
    } else {
      cap_.open(opt.path);
      if (!cap_.isOpened()) throw std::runtime_error("cannot open video '" + opt.path + "'");
    }
    auto c = datasets::load_stereo_calibration(opt.calibration);
    if (!c) throw std::runtime_error("calibration: " + c.error().detail);
    calib_ = *c;
    const double fps = opt.frame_rate > 0 ? opt.frame_rate : (cap_.get(cv::CAP_PROP_FPS) > 0 ? cap_.get(cv::CAP_PROP_FPS) : 30.0);
    period_ns_ = core::from_seconds(1.0 / fps);
    end_ = opt.seconds > 0 ? core::from_seconds(opt.seconds) : std::numeric_limits<core::TimeNs>::max();
    ctx.log->info("{} {}: {} at {:.1f} Hz", live_ ? "V4L2 device" : "video", live_ ? std::to_string(opt.device) : opt.path,
                  side_by_side_ ? "side-by-side stereo" : "mono", fps);
  }
  std::optional<Capture> next() override {
    cv::Mat frame;
    if (!cap_.read(frame) || frame.empty()) return std::nullopt;
    Capture c;
    c.stamp_ns = live_ ? core::wall_now_ns() : static_cast<core::TimeNs>(n_) * period_ns_;
    if (!live_ && c.stamp_ns > end_) return std::nullopt;
    ++n_;
    const cv::Mat gray = to_gray(frame);
    if (side_by_side_) {
      const int w = gray.cols / 2;
      c.left = gray(cv::Rect(0, 0, w, gray.rows)).clone();
      c.right = gray(cv::Rect(w, 0, w, gray.rows)).clone();
    } else {
      c.left = gray;
    }
    return c;
  }
  std::optional<core::TimeNs> next_relative_time() const override {
    if (live_) return std::nullopt;  // a device paces itself
    return static_cast<core::TimeNs>(n_) * period_ns_;
  }
  const vision::StereoCalibration& calibration() const override { return calib_; }
  bool stereo() const override { return side_by_side_; }

 private:
  bool live_, side_by_side_;
  cv::VideoCapture cap_;
  vision::StereoCalibration calib_;
  core::TimeNs period_ns_{33'000'000};
  core::TimeNs end_{0};
  std::uint64_t n_{0};
};

}  // namespace

std::unique_ptr<Source> make_source(const Options& opt, service::Context& ctx) {
  if (opt.source == Options::Source::kSynthetic) return std::make_unique<SyntheticSource>(opt, ctx);
  if (opt.source == Options::Source::kEuroc) return std::make_unique<EurocSource>(opt, ctx);
  if (opt.source == Options::Source::kKitti) return std::make_unique<KittiSource>(opt, ctx);
  if (opt.source == Options::Source::kFolder) return std::make_unique<FolderSource>(opt, ctx);
  return std::make_unique<VideoSource>(opt, ctx);
}

}  // namespace dvslam::camera_capture
