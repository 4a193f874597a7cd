// dvslam-launch: runs a deployment file (deploy/*.yaml) — starts its services, supervises them,
// optionally evaluates the run live, and stops everything on SIGINT/SIGTERM or when the sources end.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "dvslam/core/log.hpp"
#include "dvslam/launcher/evaluator.hpp"
#include "dvslam/launcher/report.hpp"
#include "dvslam/launcher/supervisor.hpp"
#include "dvslam/service/service.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

/// Polls the services until SIGINT/SIGTERM, the sources' end plus the drain time, --duration or
/// --timeout (exit code 4), printing the evaluator's progress; returns the run's exit code so far.
int supervise(dvslam::launcher::Supervisor& sup, dvslam::launcher::Evaluator* evaluator, const dvslam::launcher::EvaluatorSpec& spec,
              double duration_s, double timeout_s) {
  using Clock = std::chrono::steady_clock;
  auto to_duration = [](double s) { return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s)); };
  const auto t0 = Clock::now();
  auto next_progress = t0 + to_duration(spec.progress_period_s);
  std::optional<Clock::time_point> drain_until;
  while (!g_stop) {
    const bool alive = sup.poll(100);
    const auto now = Clock::now();
    const double elapsed = std::chrono::duration<double>(now - t0).count();
    if (evaluator && now >= next_progress) {
      std::cout << "[launcher] " << std::fixed << std::setprecision(0) << elapsed << " s: " << evaluator->progress() << std::endl;
      next_progress = now + to_duration(spec.progress_period_s);
    }
    if (!drain_until && sup.sources_done()) {
      std::cout << "[launcher] sources finished; draining for " << spec.drain_s << " s" << std::endl;
      drain_until = now + to_duration(spec.drain_s);
    }
    if (drain_until && now >= *drain_until) break;
    if (duration_s > 0 && elapsed >= duration_s) break;
    if (timeout_s > 0 && elapsed >= timeout_s) {
      std::cout << "[launcher] timeout after " << timeout_s << " s" << std::endl;
      return 4;
    }
    if (!alive) break;
  }
  return 0;
}

/// --check: the effective deployment (after the environment) and its services.
void print_check(const dvslam::launcher::Deployment& dep, const std::vector<std::string>& overrides) {
  std::cout << "deployment '" << dep.name << "': " << dep.services.size() << " services";
  if (!dep.transport_profile.empty()) std::cout << ", profile " << dep.transport_profile;
  if (dep.domain_id >= 0) std::cout << ", domain " << dep.domain_id;
  if (!dep.discovery_server.empty()) std::cout << ", discovery server " << dep.discovery_server;
  if (!dep.peers.empty()) std::cout << ", peers " << dep.peers;
  if (!dep.security_dir.empty()) std::cout << ", security " << dep.security_dir;
  std::cout << "\n";
  for (const auto& s : dep.services)
    std::cout << "  " << s.name << ": " << s.program << (s.config.empty() ? "" : " --config " + s.config)
              << (dep.security_dir.empty() || !s.service_args ? "" : " (identity " + s.security_identity + ")") << "\n";
  for (const auto& o : overrides) std::cout << "  " << o << "\n";
}

/// The state folder (absolute): <out>/state by default, emptied at launch unless --resume (an explicit
/// --state-dir is never emptied).
std::string prepare_state_dir(std::string state_dir, const std::string& out_dir, bool resume) {
  if (state_dir.empty()) {
    // A new run starts from nothing: the previous run's state (same default folder) is removed.
    state_dir = out_dir + "/state";
    if (!resume) std::filesystem::remove_all(state_dir);
  }
  std::filesystem::create_directories(state_dir);
  return std::filesystem::absolute(state_dir).string();
}

/// The evaluator's participant: the deployment's transport, the "evaluator" security identity.
dvslam::transport::ParticipantOptions evaluator_participant(const dvslam::launcher::Deployment& dep) {
  dvslam::transport::ParticipantOptions po;
  po.name = "launcher-evaluator";
  po.profile = dep.transport_profile;
  po.domain_id = dep.domain_id;
  po.discovery_server = dep.discovery_server;
  po.peers = dep.peers;
  po.security_dir = dep.security_dir;
  if (!po.security_dir.empty()) po.security_identity = "evaluator";
  return po;
}
}  // namespace

int main(int argc, char** argv) {
  using namespace dvslam;
  CLI::App app{"dvslam-launch: start, supervise and evaluate the services of a deployment file"};
  std::string file, out_dir, state_dir, log_level = "info";
  std::vector<std::string> only;
  double duration_s = 0, timeout_s = 0;
  bool no_eval = false, demo = false, check = false, resume = false, no_state = false;
  app.add_option("deployment", file, "deployment file, e.g. deploy/local.yaml")->required()->check(CLI::ExistingFile);
  app.add_option("-o,--out", out_dir, "output folder for logs, summary.json, CSVs and plots (default out/<deployment>)");
  app.add_option("--state-dir", state_dir,
                 "persistent state (estimator checkpoints, place database) passed to the services as $DVSLAM_STATE_DIR; "
                 "they resume from it on every start (default <out>/state, emptied at launch unless --resume)");
  app.add_flag("--resume", resume, "keep the default state folder of a previous run: the services resume where it stopped");
  app.add_flag("--no-state", no_state, "no state folder: services keep nothing across restarts");
  app.add_option("--only", only, "start only these services (names)")->delimiter(',');
  app.add_option("--duration", duration_s, "stop after this many seconds (0: when the sources end, or on SIGINT)");
  app.add_option("--timeout", timeout_s, "fail (exit 4) if the run has not ended after this many seconds");
  app.add_flag("--no-evaluator", no_eval, "do not evaluate even if the deployment enables it");
  app.add_flag("--demo", demo, "print the summary table at the end (used by ./dvslam demo)");
  app.add_option("-l,--log-level", log_level, "launcher log level");
  app.add_flag("--check", check, "validate the deployment file (and that every config it names exists), list its services, exit");
  app.footer(
      "Environment: wins over the deployment file's transport section, for the launcher and every service it starts:\n"
      "DVSLAM_TRANSPORT_PROFILE (transport.profile), DVSLAM_DOMAIN_ID or ROS_DOMAIN_ID (transport.domain_id),\n"
      "DVSLAM_DISCOVERY_SERVER=ip:port (transport.discovery_server), DVSLAM_PEERS=ip[,ip] (transport.peers),\n"
      "DVSLAM_SECURITY_DIR=<folder of deploy/security/make_security.sh> (transport.security_dir: DDS Security; see\n"
      "deploy/secure/*.yaml). Each value the environment replaces is printed at start (and by --check). A service\n"
      "config's own transport: keys win over both (none of deploy/config sets them).");
  CLI11_PARSE(app, argc, argv);

  try {
    core::set_log_level(log_level);
    launcher::Deployment dep = launcher::Deployment::load(file);
    // The environment (DVSLAM_TRANSPORT_PROFILE, _DOMAIN_ID, _DISCOVERY_SERVER, _PEERS, _SECURITY_DIR)
    // wins over the file's transport section, for the evaluator and for every child alike.
    const auto overrides = dep.apply_environment();
    const bool with_evaluator = dep.evaluator.enabled && !no_eval;
    const auto missing = dep.missing_security_files(with_evaluator);
    if (check) print_check(dep, overrides);
    if (!dep.security_dir.empty() && !dep.discovery_server.empty()) {
      std::cerr << "dvslam-launch: DDS Security with a Discovery Server is not supported by Fast DDS 2.9; use transport.peers "
                   "(deploy/secure/backend-ds.yaml)\n";
      return 2;
    }
    if (!missing.empty()) {
      std::cerr << "dvslam-launch: DDS Security material missing (" << missing.size() << " files, e.g. " << missing.front()
                << "); generate it with: deploy/security/make_security.sh " << dep.security_dir << "\n";
      return 2;
    }
    if (check) return 0;
    if (out_dir.empty()) out_dir = "out/" + dep.name;
    std::filesystem::create_directories(out_dir);
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    std::signal(SIGPIPE, SIG_IGN);

    launcher::Supervisor::Options sopt;
    sopt.log_dir = out_dir + "/logs";
    if (!no_state) sopt.state_dir = prepare_state_dir(state_dir, out_dir, resume);
    sopt.only = only;
    launcher::Supervisor sup(dep, sopt);

    std::unique_ptr<transport::Participant> participant;
    std::unique_ptr<launcher::Evaluator> evaluator;
    if (with_evaluator) {
      participant = std::make_unique<transport::Participant>(evaluator_participant(dep));
      evaluator = std::make_unique<launcher::Evaluator>(*participant, dep.evaluator.estimators, dep.evaluator.camera_service,
                                                        dep.evaluator.frontend_service);
    }
    // The evaluator's records grow slowly with the run; its transient buffers (DDS samples of the
    // maps, the progress lines' evaluations) are returned to the OS as in every service.
    service::MemoryTrimmer trimmer(10.0);

    std::cout << "[launcher] deployment '" << dep.name << "' (" << dep.services.size() << " services) from " << file
              << "; output in " << out_dir << (sopt.state_dir.empty() ? std::string() : "; state in " + sopt.state_dir) << std::endl;
    for (const auto& o : overrides) std::cout << "[launcher] " << o << std::endl;
    sup.start();
    const int rc = supervise(sup, evaluator.get(), dep.evaluator, duration_s, timeout_s);
    std::cout << "[launcher] stopping all services" << std::endl;
    const bool clean = sup.stop_all();
    const auto reports = sup.reports();
    for (const auto& r : reports)
      std::cout << "[launcher] " << r.name << ": exit " << r.last_exit_code << ", restarts " << r.restarts << ", cpu "
                << std::setprecision(2) << r.cpu_s << " s, max rss " << r.max_rss_mb << " MB" << std::endl;
    if (evaluator) {
      const auto summary = evaluator->summarize();
      launcher::write_run_outputs(out_dir, summary, reports, *evaluator);
      if (demo) std::cout << launcher::summary_table(summary, reports);
      std::cout << "[launcher] wrote " << out_dir << "/summary.json" << std::endl;
    }
    evaluator.reset();
    participant.reset();
    return rc == 0 && !clean ? 1 : rc;
  } catch (const core::ConfigError& e) {
    std::cerr << "dvslam-launch: configuration error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "dvslam-launch: " << e.what() << "\n";
    return 1;
  }
}
