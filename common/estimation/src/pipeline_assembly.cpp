#include "dvslam/estimation/pipeline_assembly.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "dvslam/estimation/covariance_filter.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/estimation/measurement_models.hpp"

namespace dvslam::estimation {

MonoCamera camera_of(const core::FeatureFrame& frame) {
  MonoCamera c;
  c.camera.width = static_cast<int>(frame.image_width);
  c.camera.height = static_cast<int>(frame.image_height);
  c.camera.fx = frame.fx;
  c.camera.fy = frame.fy;
  c.camera.cx = frame.cx;
  c.camera.cy = frame.cy;
  c.T_B_C = frame.T_B_C;
  return c;
}

std::string camera_mismatch(const MonoCamera& camera, const core::FeatureFrame& frame) {
  const MonoCamera f = camera_of(frame);
  const auto& a = camera.camera;
  const auto& b = f.camera;
  const bool size = a.width != b.width || a.height != b.height;
  const double dk = std::abs(a.fx - b.fx) + std::abs(a.fy - b.fy) + std::abs(a.cx - b.cx) + std::abs(a.cy - b.cy);
  const bool intrinsics = !(dk <= 1e-9);
  const bool mounting = !(((f.T_B_C.matrix() - camera.T_B_C.matrix()).cwiseAbs().maxCoeff()) <= 1e-9);
  if (!size && !intrinsics && !mounting) return {};  // every frame: no message built
  std::ostringstream why;
  if (size) why << "image " << b.width << "x" << b.height << " vs " << a.width << "x" << a.height << "; ";
  if (intrinsics) why << "intrinsics (fx " << b.fx << ", cx " << b.cx << ") vs (fx " << a.fx << ", cx " << a.cx << "); ";
  if (mounting) why << "T_B_C; ";
  std::string s = why.str();
  s.resize(s.size() - 2);
  return s;
}

std::string observation_kind_mismatch(SlamPipelineOptions::ObservationKind kind, const core::FeatureFrame& frame) {
  const bool mono_frame = !(frame.baseline > 0.0);
  if (kind == SlamPipelineOptions::ObservationKind::kStereoPoint && mono_frame)
    return "the feature frames are monocular (baseline 0: no stereo points) but pipeline.observation is stereo_point "
           "(set pipeline.observation: mono_pixel, or run the front-end without feature_frontend.mono)";
  if (kind == SlamPipelineOptions::ObservationKind::kMonoPixel && !mono_frame)
    return "the feature frames are stereo (baseline " + std::to_string(frame.baseline) +
           " m) but pipeline.observation is mono_pixel (a monocular estimator needs a monocular front-end, "
           "feature_frontend.mono: true; or set pipeline.observation: stereo_point)";
  return {};
}

std::optional<FrameRefusal> refuse_frame(SlamPipelineOptions::ObservationKind kind, const std::optional<MonoCamera>& camera,
                                         const core::FeatureFrame& frame) {
  if (auto why = observation_kind_mismatch(kind, frame); !why.empty()) return FrameRefusal{"observation_kind", why};
  if (camera)
    if (auto why = camera_mismatch(*camera, frame); !why.empty())
      return FrameRefusal{"camera_mismatch", "camera differs from the first frame's: " + why};
  return std::nullopt;
}

core::Result<std::shared_ptr<const MeasurementModel>> observation_model(SlamPipelineOptions::ObservationKind kind,
                                                                       const std::optional<MonoCamera>& camera) {
  if (kind == SlamPipelineOptions::ObservationKind::kStereoPoint)
    return std::shared_ptr<const MeasurementModel>(std::make_shared<StereoPointModel>());
  if (!camera)
    return core::make_error("config", "pipeline.observation: mono_pixel needs the camera (its intrinsics and T_B_C)");
  try {
    return std::shared_ptr<const MeasurementModel>(std::make_shared<InverseDepthModel>(camera->camera, camera->T_B_C));
  } catch (const std::exception& e) {
    return core::make_error("config", std::string("pipeline.observation: mono_pixel: unusable camera: ") + e.what());
  }
}

void prepare_filter_for(SlamFilter& filter, const MeasurementModel& model) {
  const auto* idm = dynamic_cast<const InverseDepthModel*>(&model);
  if (!idm) return;
  if (auto* cf = dynamic_cast<CovarianceSlamFilter*>(&filter)) cf->set_model_for_kind(idm->point_model());
}

std::function<std::size_t(SlamFilter&)> linear_landmark_conversion(const SlamFilter& filter) {
  if (!dynamic_cast<const CovarianceSlamFilter*>(&filter) || !dynamic_cast<const InverseDepthModel*>(&filter.model())) return {};
  return [](SlamFilter& f) {
    return convert_linear_landmarks(dynamic_cast<CovarianceSlamFilter&>(f), dynamic_cast<const InverseDepthModel&>(f.model()));
  };
}

core::Result<std::unique_ptr<SlamFilter>> assemble_filter(const PipelineSpec& spec) {
  auto model = observation_model(spec.pipeline.observation, spec.camera);
  if (!model) return model.error();
  std::unique_ptr<SlamFilter> f;
  try {
    f = spec.registry ? spec.registry->create(spec.filter, *model, spec.common, spec.filter_section)
                      : make_filter(spec.filter, *model, spec.common, spec.filter_section);
  } catch (const std::invalid_argument& e) {
    return core::make_error("config", e.what());
  }
  if (!f) return core::make_error("config", "the filter factory returned nothing for '" + spec.filter + "'");
  prepare_filter_for(*f, **model);
  return f;
}

core::Result<std::unique_ptr<SlamPipeline>> assemble_pipeline(const PipelineSpec& spec) {
  auto f = assemble_filter(spec);
  if (!f) return f.error();
  return std::make_unique<SlamPipeline>(std::move(*f), spec.pipeline);
}

}  // namespace dvslam::estimation
