// One writer per workspace: a POSIX record lock on WORKSPACE/.lock, exclusive for `run`, shared
// for the commands that only read the stages' files. The kernel drops the lock when its process
// ends, however it ends, so a killed run never leaves the workspace locked.
#pragma once

#include <string>

#include "pipeline/core/errors.h"

namespace s2m {

// Another process holds a lock that conflicts with the one asked for.
class WorkspaceBusy : public Error {
 public:
  WorkspaceBusy(const std::string& workspace, long pid, const std::string& command, bool writer);
  long pid() const { return pid_; }
  const std::string& command() const { return command_; }
  bool writer() const { return writer_; }  // the holder writes (exclusive lock)

 private:
  long pid_;
  std::string command_;
  bool writer_;
};

class WorkspaceLock {
 public:
  enum class Mode { kShared, kExclusive };
  enum class Wait { kNo, kYes };

  // Takes the lock at once or throws WorkspaceBusy naming the holder (its PID and command line);
  // with Wait::kYes waits until the holders let go instead (a workflow's jobs, which the engine
  // starts side by side). The workspace folder is created for an exclusive lock; a shared lock on
  // a folder that does not exist yet holds nothing (there is nothing to read).
  WorkspaceLock(const std::string& workspace, Mode mode, Wait wait = Wait::kNo);
  ~WorkspaceLock();
  WorkspaceLock(const WorkspaceLock&) = delete;
  WorkspaceLock& operator=(const WorkspaceLock&) = delete;

  // The process holding a lock that conflicts with `mode`, or 0 when there is none (or no
  // workspace). Does not take anything. Record locks belong to the process and closing any
  // descriptor of the file drops them: never call this while holding a WorkspaceLock.
  static long holder(const std::string& workspace, Mode mode, bool* writer = nullptr);

 private:
  int fd_ = -1;
};

// The command line of a running process as one line ("" when it cannot be read).
std::string process_command_line(long pid);

}  // namespace s2m
