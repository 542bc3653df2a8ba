// Test support: a real handcast-server process on ephemeral ports (it prints "viewer at
// http://127.0.0.1:<port>/ ... tcp://127.0.0.1:<port>", https and tls:// when it serves TLS),
// killed at the end of the test.
// Header-only; HANDCAST_SERVER_BIN names the binary.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include "support/shell.h"

namespace handcast::testing {

class ServerProcess {
 public:
  // `ephemeral_ports`: the server picks free ports (else `args` names them).
  explicit ServerProcess(const std::string& args, bool ephemeral_ports = true) {
    out_path_ =
        TempPath("server-" + std::to_string(getpid()) + "-" + std::to_string(counter_++) + ".out");
    // A file left by an earlier process of the same pid would be read before the child's shell
    // truncates it (its old ports taken for the new server's).
    std::filesystem::remove(out_path_);
    pid_ = fork();
    if (pid_ == 0) {
      const std::string cmd = std::string(HANDCAST_SERVER_BIN) +
                              (ephemeral_ports ? " --port 0 --tcp-port 0 " : " ") + args + " > " +
                              out_path_ + " 2>&1";
      execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    const std::regex re(
        "viewer at http(s?)://127\\.0\\.0\\.1:(\\d+)/.*(?:tcp|tls)://127\\.0\\.0\\.1:(\\d+)");
    while (std::chrono::steady_clock::now() < deadline) {
      const std::string text = ReadText(out_path_);
      std::smatch m;
      if (std::regex_search(text, m, re)) {
        tls = m[1] == "s";
        http_port = m[2];
        tcp_port = m[3];
        return;
      }
      int status;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        output = text;
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;
  ~ServerProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  bool up() const { return !http_port.empty(); }
  pid_t pid() const { return pid_; }
  std::string ws() const { return (tls ? "wss://127.0.0.1:" : "ws://127.0.0.1:") + http_port; }
  std::string tcp() const { return (tls ? "tls://127.0.0.1:" : "tcp://127.0.0.1:") + tcp_port; }
  // SIGKILL (a crash, a lost machine), reaped.
  void Kill() {
    if (pid_ <= 0) return;
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }
  // SIGTERM; returns the exit status (or -1).
  int Terminate(std::chrono::seconds within = std::chrono::seconds(10)) {
    if (pid_ <= 0) return -1;
    kill(pid_, SIGTERM);
    const auto deadline = std::chrono::steady_clock::now() + within;
    int status = 0;
    while (std::chrono::steady_clock::now() < deadline) {
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }
  std::string Output() const { return ReadText(out_path_); }

  std::string http_port, tcp_port, output;
  bool tls = false;

 private:
  static inline int counter_ = 0;
  pid_t pid_ = -1;
  std::string out_path_;
};

}  // namespace handcast::testing
