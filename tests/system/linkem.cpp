// linkem: a point-to-point link between two network namespaces through a TUN device in each, with
// packet loss and delay applied in user space — the system tests' stand-in for `tc netem`, which needs
// the sch_netem kernel module (absent on some CI kernels). Every IP packet the kernel routes into one
// TUN device is written to the other after `delay`, or dropped with probability `loss` (independently
// per packet, seeded). A partition is `ip link set <tun> down` on either side, as with a veth.
//
//   linkem --ns-a NS1 --dev-a TUN1 --ns-b NS2 --dev-b TUN2 [--loss 0.1] [--delay-ms 50] [--seed N]
//          [--control FIFO]    lines "loss=<p> delay_ms=<ms>" change the impairment while running
//          [--stats FILE]      packets forwarded/dropped per direction (JSON, rewritten every second and at exit)
// The TUN devices must exist (ip -n NS tuntap add dev TUN mode tun) and be configured by the caller.
// Runs until SIGTERM/SIGINT.
#include <fcntl.h>
#include <linux/if.h>
#include <linux/if_tun.h>
#include <poll.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <csignal>
#include <cstring>
#include <deque>
#include <fstream>
#include <iostream>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

/// Opens the existing TUN device `dev` inside network namespace `ns` (the fd stays bound to it).
int open_tun(const std::string& ns, const std::string& dev) {
  const std::string path = "/var/run/netns/" + ns;
  const int nsfd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (nsfd < 0) throw std::runtime_error("cannot open " + path + ": " + std::strerror(errno));
  if (::setns(nsfd, CLONE_NEWNET) != 0) throw std::runtime_error("setns " + ns + ": " + std::strerror(errno));
  ::close(nsfd);
  const int fd = ::open("/dev/net/tun", O_RDWR | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw std::runtime_error(std::string("cannot open /dev/net/tun: ") + std::strerror(errno));
  ifreq ifr{};
  ifr.ifr_flags = IFF_TUN | IFF_NO_PI;
  std::strncpy(ifr.ifr_name, dev.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd, TUNSETIFF, &ifr) != 0) throw std::runtime_error("TUNSETIFF " + dev + " in " + ns + ": " + std::strerror(errno));
  return fd;
}

struct Packet {
  std::chrono::steady_clock::time_point due;
  std::vector<char> bytes;
};

struct Direction {
  int in{-1}, out{-1};
  std::deque<Packet> queue;  // constant delay: release order = arrival order
  std::uint64_t forwarded{0}, dropped{0}, write_failed{0};
};

struct Impairment {
  std::mutex m;
  double loss{0};
  double delay_ms{0};
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"linkem: a lossy, delayed point-to-point link between two network namespaces (TUN, user space)"};
  std::string ns_a, ns_b, dev_a, dev_b, control, stats;
  double loss = 0, delay_ms = 0;
  unsigned seed = 1;
  app.add_option("--ns-a", ns_a, "first network namespace")->required();
  app.add_option("--dev-a", dev_a, "TUN device in the first namespace")->required();
  app.add_option("--ns-b", ns_b, "second network namespace")->required();
  app.add_option("--dev-b", dev_b, "TUN device in the second namespace")->required();
  app.add_option("--loss", loss, "packet loss probability, each direction")->check(CLI::Range(0.0, 1.0));
  app.add_option("--delay-ms", delay_ms, "one-way delay (ms)")->check(CLI::Range(0.0, 10000.0));
  app.add_option("--seed", seed, "random seed of the loss process");
  app.add_option("--control", control, "FIFO: lines 'loss=<p> delay_ms=<ms>' change the impairment while running");
  app.add_option("--stats", stats, "write packet counts per direction to this file at exit (JSON)");
  CLI11_PARSE(app, argc, argv);

  Impairment imp;
  imp.loss = loss;
  imp.delay_ms = delay_ms;
  Direction ab, ba;
  try {
    const int a = open_tun(ns_a, dev_a);
    const int b = open_tun(ns_b, dev_b);
    ab.in = a;
    ab.out = b;
    ba.in = b;
    ba.out = a;
  } catch (const std::exception& e) {
    std::cerr << "linkem: " << e.what() << "\n";
    return 1;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  std::thread control_thread;
  if (!control.empty()) {
    control_thread = std::thread([&] {
      while (!g_stop) {
        const int fd = ::open(control.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
        if (fd < 0) {
          std::this_thread::sleep_for(std::chrono::milliseconds(100));
          continue;
        }
        std::string buf;
        char chunk[256];
        while (!g_stop) {
          const ssize_t n = ::read(fd, chunk, sizeof chunk);
          if (n > 0) {
            buf.append(chunk, static_cast<std::size_t>(n));
            std::size_t nl;
            while ((nl = buf.find('\n')) != std::string::npos) {
              std::istringstream line(buf.substr(0, nl));
              buf.erase(0, nl + 1);
              std::string kv;
              std::lock_guard<std::mutex> lock(imp.m);
              while (line >> kv) {
                if (kv.rfind("loss=", 0) == 0) imp.loss = std::stod(kv.substr(5));
                if (kv.rfind("delay_ms=", 0) == 0) imp.delay_ms = std::stod(kv.substr(9));
              }
              std::cerr << "linkem: loss " << imp.loss << ", delay " << imp.delay_ms << " ms\n";
            }
          } else {
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
          }
        }
        ::close(fd);
      }
    });
  }

  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<char> buf(65536);
  auto flush = [&](Direction& d, std::chrono::steady_clock::time_point now) {
    while (!d.queue.empty() && d.queue.front().due <= now) {
      if (::write(d.out, d.queue.front().bytes.data(), d.queue.front().bytes.size()) < 0) ++d.write_failed;  // device down: lost
      else ++d.forwarded;
      d.queue.pop_front();
    }
  };
  auto write_stats = [&] {
    if (stats.empty()) return;
    {
      std::ofstream f(stats + ".tmp");
      f << "{\"a_to_b\": {\"forwarded\": " << ab.forwarded << ", \"dropped\": " << ab.dropped << ", \"write_failed\": " << ab.write_failed
        << "}, \"b_to_a\": {\"forwarded\": " << ba.forwarded << ", \"dropped\": " << ba.dropped << ", \"write_failed\": " << ba.write_failed
        << "}}\n";
    }
    std::rename((stats + ".tmp").c_str(), stats.c_str());
  };
  auto last_stats = std::chrono::steady_clock::now();
  while (!g_stop) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_stats > std::chrono::seconds(1)) {
      write_stats();
      last_stats = now;
    }
    flush(ab, now);
    flush(ba, now);
    int timeout_ms = 50;
    for (auto* d : {&ab, &ba})
      if (!d->queue.empty()) {
        const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(d->queue.front().due - now).count();
        timeout_ms = std::min<int>(timeout_ms, static_cast<int>(std::max<long long>(0, wait)));
      }
    pollfd fds[2] = {{ab.in, POLLIN, 0}, {ba.in, POLLIN, 0}};
    if (::poll(fds, 2, timeout_ms) <= 0) continue;
    double p_loss, d_ms;
    {
      std::lock_guard<std::mutex> lock(imp.m);
      p_loss = imp.loss;
      d_ms = imp.delay_ms;
    }
    const auto delay = std::chrono::microseconds(static_cast<long long>(d_ms * 1000.0));
    for (int i = 0; i < 2; ++i) {
      if (!(fds[i].revents & POLLIN)) continue;
      Direction& d = i == 0 ? ab : ba;
      for (int k = 0; k < 256; ++k) {  // drain what is there
        const ssize_t n = ::read(d.in, buf.data(), buf.size());
        if (n <= 0) break;
        if (p_loss > 0 && uni(rng) < p_loss) {
          ++d.dropped;
          continue;
        }
        d.queue.push_back({std::chrono::steady_clock::now() + delay, std::vector<char>(buf.begin(), buf.begin() + n)});
      }
    }
  }
  if (control_thread.joinable()) control_thread.join();
  write_stats();
  return 0;
}
