#include "pipeline/app/workspace_lock.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace s2m {

namespace {

std::string lock_path(const std::string& workspace) { return (fs::path(workspace) / ".lock").string(); }

struct flock whole_file(short type) {
  struct flock fl {};
  fl.l_type = type;
  fl.l_whence = SEEK_SET;
  fl.l_start = 0;
  fl.l_len = 0;  // to the end, however long the file grows
  return fl;
}

// The conflicting holder of `fd`'s file for a lock of `type`, or 0.
long conflicting_pid(int fd, short type, bool* writer) {
  struct flock fl = whole_file(type);
  if (::fcntl(fd, F_GETLK, &fl) != 0 || fl.l_type == F_UNLCK) return 0;
  if (writer != nullptr) *writer = fl.l_type == F_WRLCK;
  return static_cast<long>(fl.l_pid);
}

}  // namespace

std::string process_command_line(long pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/cmdline", std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!text.empty() && text.back() == '\0') text.pop_back();
  for (char& c : text) {
    if (c == '\0' || c == '\n') c = ' ';
  }
  // The executable as its file name: a full path adds nothing to "which command".
  const size_t space = text.find(' ');
  const size_t slash = text.rfind('/', space);
  if (slash != std::string::npos) text.erase(0, slash + 1);
  return text;
}

WorkspaceBusy::WorkspaceBusy(const std::string& workspace, long pid, const std::string& command, bool writer)
    : Error(workspace + ": in use by process " + std::to_string(pid) +
            (command.empty() ? std::string() : " (" + command + ")") +
            (writer ? ", which is writing it" : ", which is reading it") +
            "; wait for it to end, or stop it"),
      pid_(pid),
      command_(command),
      writer_(writer) {}

WorkspaceLock::WorkspaceLock(const std::string& workspace, Mode mode, Wait wait) {
  std::error_code ec;
  if (mode == Mode::kShared && !fs::is_directory(workspace, ec)) return;
  fs::create_directories(workspace, ec);
  if (ec) throw IoError(workspace, "cannot create the workspace folder: " + ec.message());
  const std::string path = lock_path(workspace);
  // A read-only workspace can still be read: a shared lock needs only a readable file.
  fd_ = ::open(path.c_str(), (mode == Mode::kExclusive ? O_RDWR : O_RDONLY) | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0 && mode == Mode::kShared) return;  // no lock file and none can be made: nobody writes here
  if (fd_ < 0) throw IoError(path, std::string("cannot open the workspace lock: ") + std::strerror(errno));
  const short type = mode == Mode::kExclusive ? F_WRLCK : F_RDLCK;
  struct flock fl = whole_file(type);
  int status = 0;
  do {
    status = ::fcntl(fd_, wait == Wait::kYes ? F_SETLKW : F_SETLK, &fl);
  } while (status != 0 && errno == EINTR && wait == Wait::kYes);
  if (status == 0) return;
  const int error = errno;
  bool writer = false;
  const long pid = conflicting_pid(fd_, type, &writer);
  ::close(fd_);
  fd_ = -1;
  if (error != EACCES && error != EAGAIN) {
    throw IoError(path, std::string("cannot lock the workspace: ") + std::strerror(error));
  }
  throw WorkspaceBusy(workspace, pid, pid > 0 ? process_command_line(pid) : "", writer);
}

WorkspaceLock::~WorkspaceLock() {
  if (fd_ >= 0) ::close(fd_);  // closing drops the lock
}

long WorkspaceLock::holder(const std::string& workspace, Mode mode, bool* writer) {
  const int fd = ::open(lock_path(workspace).c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return 0;
  const long pid = conflicting_pid(fd, mode == Mode::kExclusive ? F_WRLCK : F_RDLCK, writer);
  ::close(fd);
  return pid;
}

}  // namespace s2m
