// Firmware simulator: the real controller code on a pseudo-terminal, in simulated time.
// Simulated time runs at --speed times wall-clock time (fast-forward); every action happens at its
// exact scheduled simulated time, so step times do not depend on host load.
//   rig_sim [--speed S] [--probe-gain COUNTS_PER_MM] [--probe-offset COUNTS] [--probe-noise COUNTS]
//           [--seed N] [--steps-per-mm N] [--switch-mm MM] [--step-log PATH]
//           [--board-max-step-rate HZ]   (a board that cannot step faster: BOARD_MAX_STEP_RATE_HZ)
//           [--probe-wave MM:HZ]         (a regular wave at the probe: level + MM * sin(2 pi HZ t), board time)
//           [--probe-channels N]         (probe ADC inputs, 1..4, default 3: the virtual flume's probes)
//           [--probe-channel-gains G0,G1,...]  (each input's counts per mm; default --probe-gain for all)
//           [--probe-water PATH]         (SIMULATION ONLY: the water at the probe as a table the host writes, see
//                                         sim_hal.h; default SOCKET_PATH.water with --socket, none on a pty)
//           [--trigger-out HOST:PORT]... (the trigger line's rising edges as UDP datagrams: see sim_hal.h)
//           [--socket PATH]              (the serial cable as a Unix stream socket at PATH instead of a pty)
// Prints "PTY <path>" (or "SOCKET <path>") on stdout once the port is ready.  SIGUSR1 asserts the e-stop input,
// SIGUSR2 releases it, SIGTERM/SIGINT end the simulator.
//
// Why a socket: bytes written to a pty reach its other end through a kernel worker thread (the tty flip
// buffer is flushed by a workqueue item that runs at normal priority), so on a loaded PC a heartbeat the host
// wrote on time can sit in the kernel for 200+ ms and the watchdog fires although host and simulator both ran
// on time (measured: host writes at most 78 ms apart, simulator reads up to 269 ms apart, both at SCHED_RR).
// A real board's USB serial port has no such stage between host and board; a Unix socket hands the bytes to
// the reader directly, so it is the cable the station's simulated rig uses.  The pty stays for other tools.
#include <arpa/inet.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "../src/controller.h"
#include "sim_hal.h"

static volatile sig_atomic_t g_quit = 0, g_estop = -1;
static void on_signal(int s) {
  if (s == SIGUSR1) g_estop = 1;
  else if (s == SIGUSR2) g_estop = 0;
  else g_quit = 1;
}

static int usage(const char* msg) {
  std::fprintf(stderr, "rig_sim: %s\n", msg);
  return 2;
}

int main(int argc, char** argv) {
  SimHal hal;
  double speed = 1.0, switch_mm = -5.0;
  const char* log_path = nullptr;
  const char* socket_path = nullptr;
  std::string water_path;
  long board_max_step_rate = 0;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (i + 1 >= argc) return usage(("missing value after " + a).c_str());
    const char* v = argv[++i];
    if (a == "--speed") speed = std::atof(v);
    else if (a == "--probe-gain") hal.gain = std::atof(v);
    else if (a == "--probe-offset") hal.offset = std::atof(v);
    else if (a == "--probe-noise") hal.noise = std::atof(v);
    else if (a == "--seed") hal.rng = std::strtoull(v, nullptr, 10) * 0x9E3779B97F4A7C15ull + 1;
    else if (a == "--steps-per-mm") hal.steps_per_mm = std::atof(v);
    else if (a == "--switch-mm") switch_mm = std::atof(v);
    else if (a == "--step-log") log_path = v;
    else if (a == "--socket") socket_path = v;
    else if (a == "--probe-water") water_path = v;
    else if (a == "--probe-channels") {
      const int n = std::atoi(v);
      if (n < 1 || n > 4) return usage("--probe-channels N: 1 to 4 probe ADC inputs");
      hal.n_probes = uint8_t(n);
    }
    else if (a == "--probe-channel-gains") {  // G0,G1,…: each input's counts per mm (a real rig's probes differ)
      std::string rest = v;
      for (int c = 0; c < 4 && !rest.empty(); ++c) {
        const size_t comma = rest.find(',');
        hal.channel_gain[c] = std::atof(rest.substr(0, comma).c_str());
        rest = comma == std::string::npos ? "" : rest.substr(comma + 1);
      }
    }
    else if (a == "--board-max-step-rate") board_max_step_rate = std::atol(v);
    else if (a == "--probe-wave") {
      if (std::sscanf(v, "%lf:%lf", &hal.wave_mm, &hal.wave_hz) != 2 || !(hal.wave_hz >= 0))
        return usage("--probe-wave MM:HZ (amplitude in mm, frequency in Hz)");
    }
    else if (a == "--trigger-out") {
      const char* colon = std::strrchr(v, ':');
      if (colon == nullptr || hal.n_trigger_to >= 4) return usage("--trigger-out HOST:PORT (at most 4)");
      sockaddr_in& to = hal.trigger_to[hal.n_trigger_to];
      to.sin_family = AF_INET;
      to.sin_port = htons(uint16_t(std::atoi(colon + 1)));
      if (inet_pton(AF_INET, std::string(v, colon).c_str(), &to.sin_addr) != 1 || to.sin_port == 0)
        return usage("--trigger-out needs an IPv4 HOST:PORT such as 127.0.0.1:40000");
      ++hal.n_trigger_to;
    }
    else return usage(("unknown option " + a).c_str());
  }
  if (!(speed > 0 && speed <= 10000)) return usage("--speed must be in (0, 10000]");
  if (!(hal.steps_per_mm > 0)) return usage("--steps-per-mm must be > 0");
  if (board_max_step_rate < 0) return usage("--board-max-step-rate must be >= 0 Hz");
  hal.switch_at = int64_t(std::floor(switch_mm * hal.steps_per_mm));
  if (log_path && !(hal.step_log = std::fopen(log_path, "w"))) return usage("cannot open --step-log");
  if (hal.n_trigger_to > 0 && (hal.trigger_fd = socket(AF_INET, SOCK_DGRAM, 0)) < 0)
    return usage("cannot open the --trigger-out socket");

  int master = -1, slave = -1, listener = -1;
  std::string port_line;
  if (socket_path != nullptr) {  // the cable as a Unix stream socket: one host at a time, reconnects accepted
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (std::strlen(socket_path) >= sizeof(addr.sun_path))
      return usage("--socket PATH must be shorter than 108 bytes");
    std::strcpy(addr.sun_path, socket_path);
    listener = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    unlink(socket_path);
    if (listener < 0 || bind(listener, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
        listen(listener, 1) != 0)
      return usage("cannot listen on --socket PATH");
    port_line = std::string("SOCKET ") + socket_path;
  } else {
    master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) return usage("posix_openpt failed");
    const char* name = ptsname(master);
    slave = open(name, O_RDWR | O_NOCTTY);  // held open: the port survives host reconnects
    if (slave < 0) return usage("cannot open pty slave");
    termios tio{};
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    hal.fd = master;
    port_line = std::string("PTY ") + name;
  }

  struct sigaction sa{};
  sa.sa_handler = on_signal;
  for (int s : {SIGTERM, SIGINT, SIGUSR1, SIGUSR2, SIGHUP}) sigaction(s, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  rig::Controller ctl(hal, uint32_t(std::lround(speed * 1000.0)));
  ctl.set_board_step_ceiling(uint32_t(board_max_step_rate));
  using clock = std::chrono::steady_clock;
  const auto wall0 = clock::now();
  timespec mono0{};
  clock_gettime(CLOCK_MONOTONIC, &mono0);  // steady_clock is CLOCK_MONOTONIC: the host's time.monotonic()
  hal.mono0_s = double(mono0.tv_sec) + double(mono0.tv_nsec) * 1e-9;
  hal.speed = speed;
  if (water_path.empty() && socket_path != nullptr) water_path = std::string(socket_path) + ".water";
  if (!water_path.empty()) {  // the host's water table: re-read whenever the file changes, dropped when removed
    std::thread([&hal, water_path] {
      struct stat seen{};
      bool have = false;
      while (!g_quit) {
        struct stat now{};
        if (stat(water_path.c_str(), &now) != 0) {
          if (have) hal.set_water(nullptr);
          have = false;
        } else if (!have || now.st_ino != seen.st_ino || now.st_mtim.tv_nsec != seen.st_mtim.tv_nsec ||
                   now.st_mtim.tv_sec != seen.st_mtim.tv_sec || now.st_size != seen.st_size) {
          unsigned long long token = 0;
          auto w = read_sim_water(water_path.c_str(), &token);
          if (w) {  // in use from now on: tell the host which table (PATH.ok holds its token)
            hal.set_water(std::move(w));
            const std::string ok_path = water_path + ".ok", tmp = ok_path + ".tmp";
            if (FILE* a = std::fopen(tmp.c_str(), "w")) {
              std::fprintf(a, "%llu\n", token);
              std::fclose(a);
              std::rename(tmp.c_str(), ok_path.c_str());
            }
          }  // an unreadable or half-written file: read again when it changes
          seen = now;
          have = true;
        }
        usleep(5000);
      }
    }).detach();
  }
  auto sim_at_wall = [&]() {
    const double us = double(std::chrono::duration_cast<std::chrono::nanoseconds>(clock::now() - wall0).count()) / 1e3;
    return uint64_t(us * speed);
  };
  uint64_t sim_now = 0;

  // The UART: a reader thread takes bytes the moment they arrive and stamps them with the board time of
  // arrival; the main loop plays actions and input in time order.  So a simulator that falls behind the
  // wall clock (a loaded PC, a high --speed) still sees a heartbeat when it was sent, not when it got to it:
  // WATCHDOG fires only on frames that really came late, as on a board.
  struct Chunk {
    uint64_t at;
    std::vector<uint8_t> bytes;
  };
  std::deque<Chunk> inbox;
  std::mutex inbox_lock;
  int wake[2];
  if (pipe(wake) != 0) return usage("pipe failed");
  fcntl(wake[0], F_SETFL, fcntl(wake[0], F_GETFL) | O_NONBLOCK);
  std::thread uart([&] {
    uint8_t rx[4096];
    int conn = master;  // -1 with --socket until a host connects
    while (!g_quit) {
      if (conn < 0) {
        pollfd q{listener, POLLIN, 0};
        if (poll(&q, 1, 100) <= 0) continue;
        conn = accept4(listener, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        hal.fd = conn;
        continue;
      }
      pollfd q{conn, POLLIN, 0};
      if (poll(&q, 1, 100) <= 0) continue;
      const ssize_t n = read(conn, rx, sizeof(rx));
      if (n <= 0) {
        if (listener >= 0 && (n == 0 || (errno != EAGAIN && errno != EINTR))) {  // the host hung up
          hal.fd = -1;
          close(conn);
          conn = -1;
          continue;
        }
        usleep(2000);  // the host closed its end of the pty (a reconnect): wait for it to open again
        continue;
      }
      {
        std::lock_guard<std::mutex> g(inbox_lock);
        inbox.push_back({sim_at_wall(), std::vector<uint8_t>(rx, rx + n)});
      }
      const uint8_t one = 1;
      (void)!write(wake[1], &one, 1);
    }
  });
  uart.detach();
  auto next_input = [&](uint64_t* at) {
    std::lock_guard<std::mutex> g(inbox_lock);
    if (inbox.empty()) return false;
    *at = inbox.front().at;
    return true;
  };
  // Every action and every input up to board time `target`, in time order.
  auto advance_to = [&](uint64_t target) {
    for (;;) {
      uint64_t t_in = rig::Controller::kNever;
      const bool have = next_input(&t_in) && t_in <= target;
      const uint64_t d = ctl.next_due();
      if (d <= target && (!have || d < t_in)) {
        sim_now = d > sim_now ? d : sim_now;
        ctl.service(sim_now);
      } else if (have) {
        Chunk c;
        {
          std::lock_guard<std::mutex> g(inbox_lock);
          c = std::move(inbox.front());
          inbox.pop_front();
        }
        sim_now = c.at > sim_now ? c.at : sim_now;
        ctl.on_bytes(c.bytes.data(), c.bytes.size(), sim_now);
      } else {
        break;
      }
    }
    if (target > sim_now) sim_now = target;
  };

  std::printf("%s\n", port_line.c_str());
  std::fflush(stdout);
  uint8_t drain[256];
  while (!g_quit) {
    advance_to(sim_at_wall());
    if (g_estop >= 0) {
      hal.estop = g_estop == 1;
      g_estop = -1;
      ctl.service(sim_now);
    }
    const uint64_t d = ctl.next_due();
    double wait_us = d == rig::Controller::kNever ? 50000.0 : double(d - sim_now) / speed;
    if (wait_us > 50000.0) wait_us = 50000.0;
    if (wait_us > 2000.0 && hal.step_log) std::fflush(hal.step_log);
    timespec ts{time_t(wait_us / 1e6), long(std::fmod(wait_us, 1e6) * 1e3)};
    pollfd p{wake[0], POLLIN, 0};
    if (ppoll(&p, 1, &ts, nullptr) > 0) {
      while (read(wake[0], drain, sizeof(drain)) > 0) {
      }
    }
  }
  if (hal.step_log) std::fclose(hal.step_log);
  if (listener >= 0) {
    close(listener);
    unlink(socket_path);
  } else {
    close(slave);
    close(master);
  }
  return 0;
}
