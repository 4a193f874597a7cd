#pragma once
/// The one place that assembles a SlamPipeline from (filter kind, observation kind, camera, options)
/// (issue 19): the measurement model the observation kind needs, the filter from the registry, the
/// extra model a monocular covariance filter updates its converted XYZ landmarks with (§4.2), and the
/// checks that the combination can be served. The estimator service, dvslam-sim's offline runner and
/// tests build their pipelines through it, so none of them needs to know the concrete filter classes.
///
///   PipelineSpec spec;
///   spec.filter = "ekf";
///   spec.pipeline.observation = SlamPipelineOptions::ObservationKind::kMonoPixel;
///   spec.camera = MonoCamera{left, T_B_C};
///   auto p = assemble_pipeline(spec);   // core::Result<std::unique_ptr<SlamPipeline>>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"

namespace dvslam::estimation {

/// The camera a monocular pipeline observes through: the rectified left camera and its pose on the
/// robot (B).
struct MonoCamera {
  core::PinholeCamera camera;
  core::Isometry3 T_B_C{core::Isometry3::Identity()};
};

/// The camera a feature frame was made with (its rectified left intrinsics and mounting).
MonoCamera camera_of(const core::FeatureFrame& frame);
/// Empty when the frame was made with `camera` (to 1e-9 px / 1e-9 m); otherwise what differs.
std::string camera_mismatch(const MonoCamera& camera, const core::FeatureFrame& frame);

/// Empty when a pipeline observing `kind` can use `frame`; otherwise why not, naming the key: a
/// monocular frame (baseline 0: no stereo points) cannot feed `pipeline.observation: stereo_point`,
/// and a stereo frame is refused by `mono_pixel` (a monocular estimator belongs with a monocular
/// front-end, `feature_frontend.mono: true`; on stereo frames it would silently ignore the depth).
std::string observation_kind_mismatch(SlamPipelineOptions::ObservationKind kind, const core::FeatureFrame& frame);

/// Why a pipeline of `kind` (monocular: with `camera`, the first frame's) cannot use `frame`: the
/// status counter (`observation_kind`, `camera_mismatch`) and the message; empty when it can.
struct FrameRefusal {
  std::string counter;
  std::string why;
};
std::optional<FrameRefusal> refuse_frame(SlamPipelineOptions::ObservationKind kind, const std::optional<MonoCamera>& camera,
                                         const core::FeatureFrame& frame);

/// §4.2's conversion of linear-enough inverse-depth landmarks to XYZ points for `filter` (a covariance
/// filter with an inverse-depth model), or an empty function where it does not apply. The one place
/// that knows the concrete classes: the pipeline only calls what it is given.
std::function<std::size_t(SlamFilter&)> linear_landmark_conversion(const SlamFilter& filter);

struct PipelineSpec {
  std::string filter{"ekf"};
  SlamPipelineOptions pipeline;
  FilterOptions common;
  /// The filter's own YAML section (nullptr: defaults).
  core::ConfigNode* filter_section{nullptr};
  /// Required for pipeline.observation: mono_pixel (InverseDepthModel), ignored for stereo_point.
  std::optional<MonoCamera> camera;
  /// The registry to create the filter from (nullptr: builtin_filters()).
  const FilterRegistry* registry{nullptr};
};

/// The measurement model of an observation kind: StereoPointModel, or InverseDepthModel of the camera.
/// An error (kind "config") when mono_pixel has no camera or the camera is unusable.
core::Result<std::shared_ptr<const MeasurementModel>> observation_model(SlamPipelineOptions::ObservationKind kind,
                                                                       const std::optional<MonoCamera>& camera);

/// Lets `filter` update the landmarks the pipeline converts from inverse depth to XYZ (§4.2): the
/// covariance filters get the inverse-depth model's point model; the information filters keep every
/// landmark in inverse depth. A no-op for other models.
void prepare_filter_for(SlamFilter& filter, const MeasurementModel& model);

/// The filter of `spec` with its model (prepared as above), without the pipeline around it.
core::Result<std::unique_ptr<SlamFilter>> assemble_filter(const PipelineSpec& spec);

/// The whole pipeline. Errors (kind "config"): an unknown filter, bad filter options, mono_pixel
/// without a camera.
core::Result<std::unique_ptr<SlamPipeline>> assemble_pipeline(const PipelineSpec& spec);

}  // namespace dvslam::estimation
