#pragma once
/// Deployment files (deploy/*.yaml): which services one host starts, with which configs, and how the
/// launcher supervises them.
///
///   deployment:
///     name: local
///     transport: {profile: dvslam_local, domain_id: 0, discovery_server: ""}   # exported to children;
///     # the DVSLAM_* environment wins over it (apply_environment)
///     # transport.peers: "ip[,ip...]" unicast discovery without multicast (no discovery server)
///     # transport.security_dir: DDS Security material (deploy/security/make_security.sh), relative
///     # to the deployment file; every service gets DVSLAM_SECURITY_DIR/_IDENTITY (deploy/secure/*.yaml)
///     startup_delay_s: 2      # common source epoch = launch time + this (sources start in step)
///     stop_timeout_s: 10
///   services:
///     - name: estimator-ekf            # instance name (also --name of the child)
///       program: dvslam-estimator      # looked up beside dvslam-launch, then in PATH
///       config: configs/estimator_ekf.yaml   # relative to the deployment file
///       args: []
///       env: {KEY: value}
///       restart: on-failure            # never | on-failure | always
///       max_restarts: 10
///       role: worker                   # worker | source: the run ends when every source exited cleanly
///       service_args: true             # pass --config/--name (false for other programs, e.g. fastdds)
///   evaluator:
///     enabled: true
///     estimators: [ekf, seif, asvsf]
///     drain_s: 5
#include <map>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"

namespace dvslam::launcher {

struct ServiceSpec {
  std::string name;
  std::string program;
  std::string config;  ///< absolute after load()
  std::vector<std::string> args;
  std::map<std::string, std::string> env;
  std::string restart{"on-failure"};
  int max_restarts{10};
  std::string role{"worker"};
  double start_delay_s{0.0};
  /// Pass `--config <config> --name <name>` before `args` (our services); false for other programs
  /// (e.g. `fastdds discovery`), which get `args` only.
  bool service_args{true};
  /// DDS Security identity (deploy/security): default derived from the program, e.g.
  /// dvslam-estimator → estimator, dvslam-camera-capture → camera_capture.
  std::string security_identity;
};

struct EvaluatorSpec {
  bool enabled{false};
  std::vector<std::string> estimators;
  std::string camera_service{"camera"};      ///< its status "processed" = frames published
  std::string frontend_service{"frontend"};  ///< its status "processed" = frames processed
  double drain_s{5.0};
  double progress_period_s{10.0};
};

struct Deployment {
  std::string name{"deployment"};
  std::string file;
  std::string transport_profile;
  int domain_id{-1};
  std::string discovery_server;
  /// Unicast discovery peers "ip[,ip...]" (transport.peers; DVSLAM_PEERS of the children).
  std::string peers;
  std::string security_dir;
  double startup_delay_s{2.0};
  double stop_timeout_s{10.0};
  std::vector<ServiceSpec> services;
  EvaluatorSpec evaluator;

  /// Parse a deployment file; throws core::ConfigError naming the file and key.
  static Deployment load(const std::string& path);

  /// The environment wins over the file's `deployment.transport`: DVSLAM_TRANSPORT_PROFILE,
  /// DVSLAM_DOMAIN_ID (else ROS_DOMAIN_ID), DVSLAM_DISCOVERY_SERVER, DVSLAM_PEERS and
  /// DVSLAM_SECURITY_DIR replace the file's value when set and not empty, for the launcher's own
  /// participant and for every child (which inherit the same variables). A host's or a container's
  /// environment is where one deployment is adapted to where it runs (docker-compose sets it for every
  /// container), while the file is shared by all hosts; so the two can never disagree inside one
  /// launcher. Returns one line per value the environment changed, naming the file's value; throws
  /// core::ConfigError for a domain id that is not a number in [0, 232].
  std::vector<std::string> apply_environment();

  /// DDS Security identities this host uses: each of our services (service_args), plus "evaluator"
  /// when `with_evaluator`. Empty without security_dir.
  std::vector<std::string> security_identities(bool with_evaluator) const;
  /// Files of security_dir those identities need that do not exist (empty: complete, or no security).
  std::vector<std::string> missing_security_files(bool with_evaluator) const;
};

/// Refuses (core::ConfigError naming the estimator's config and `estimator.pipeline.observation`) a
/// deployment whose estimators read feature frames of the other kind than the front-end on their topic
/// makes: a monocular front-end (`feature_frontend.mono: true`) with a stereo_point estimator, or a
/// stereo front-end with a mono_pixel one. Called by Deployment::load.
void check_observation_kinds(const std::vector<ServiceSpec>& services, const std::string& file);

}  // namespace dvslam::launcher
