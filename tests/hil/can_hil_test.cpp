// Two processes exchange frames through a real scooter-canbus process: starts the broker,
// an "ecu" peer and a "daemon" peer (can_hil_peer), and passes when the daemon's round
// trips all check out, the ECU saw no bad frame and the broker stops cleanly on SIGTERM.
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace {

pid_t spawn(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0) return -1;
  return pid;
}

// Exit status of `pid`, or -1 when it has not ended within the limit (it is then killed).
int wait_exit(pid_t pid, std::chrono::seconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  int status = 0;
  while (std::chrono::steady_clock::now() < end) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return -1;
}

bool connectable(const std::string& path) {
  const int fd = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strncpy(address.sun_path, path.c_str(), sizeof(address.sun_path) - 1);
  const bool ok = connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) == 0;
  close(fd);
  return ok;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s SCOOTER_CANBUS CAN_HIL_PEER\n", argv[0]);
    return 2;
  }
  char pattern[] = "/tmp/scooter-can-hil-XXXXXX";
  if (mkdtemp(pattern) == nullptr) {
    std::perror("mkdtemp");
    return 1;
  }
  const std::string dir = pattern;
  const std::string path = dir + "/can.sock";

  int failures = 0;
  const pid_t broker = spawn({argv[1], path});
  if (broker < 0) {
    std::fprintf(stderr, "cannot start %s\n", argv[1]);
    return 1;
  }
  const auto ready_by = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!connectable(path) && std::chrono::steady_clock::now() < ready_by) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const pid_t ecu = spawn({argv[2], "ecu", path});
  const pid_t daemon = spawn({argv[2], "daemon", path, "300"});
  if (ecu < 0 || daemon < 0) {
    std::fprintf(stderr, "cannot start %s\n", argv[2]);
    return 1;
  }
  const int daemon_status = wait_exit(daemon, std::chrono::seconds(150));
  const int ecu_status = wait_exit(ecu, std::chrono::seconds(30));
  std::printf("daemon exit %d, ecu exit %d\n", daemon_status, ecu_status);
  failures += daemon_status != 0;
  failures += ecu_status != 0;

  kill(broker, SIGTERM);
  const int broker_status = wait_exit(broker, std::chrono::seconds(20));
  std::printf("broker exit %d\n", broker_status);
  failures += broker_status != 0;
  if (std::filesystem::exists(path)) {
    std::fprintf(stderr, "the broker left its socket %s behind\n", path.c_str());
    ++failures;
  }
  std::filesystem::remove_all(dir);
  std::printf("%s\n", failures == 0 ? "PASS" : "FAIL");
  return failures == 0 ? 0 : 1;
}
