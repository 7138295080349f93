// Staleness rules and run selection of the stage runner, on two small test stages whose outputs
// are plain text derived from their inputs, so every expected rerun can be stated exactly.
#include "pipeline/app/runner.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "pipeline/app/workspace_lock.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "scan2mesh/version.h"
#include "tests/test_support.h"

namespace fs = std::filesystem;

namespace s2m {
namespace {

struct CopyOptions {
  std::string suffix = "!";  // appended to each copied file
  bool fail = false;         // throw instead of writing (to test failure records)
};

const Schema<CopyOptions>& copy_schema() {
  static const Schema<CopyOptions> s = [] {
    Schema<CopyOptions> x("copy", "test stage: copies each scan with a suffix");
    x.option("suffix", &CopyOptions::suffix, "text appended");
    x.option("fail", &CopyOptions::fail, "fail instead of writing");
    return x;
  }();
  return s;
}

struct ConcatOptions {
  int repeat = 1;  // how often the concatenation is repeated
};

const Schema<ConcatOptions>& concat_schema() {
  static const Schema<ConcatOptions> s = [] {
    Schema<ConcatOptions> x("concat", "test stage: concatenates the copies");
    x.option("repeat", &ConcatOptions::repeat, "", Range::AtLeast(1), "repetitions");
    return x;
  }();
  return s;
}

class CopyStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return copy_schema(); }
  bool uses_prior_poses() const override { return true; }  // as the registration stages
  std::vector<std::string> inputs(const Project& p, const Workspace&) const override {
    std::vector<std::string> in;
    for (const auto& s : p.scans) in.push_back(s.path);
    return in;
  }
  std::vector<std::string> outputs(const Project& p, const Workspace& ws) const override {
    std::vector<std::string> out;
    for (const auto& s : p.scans) out.push_back(ws.file("copy", s.name + ".txt"));
    return out;
  }
  void check(const Project&, IssueList*) const override {}
  void run(StageContext& ctx) const override {
    ++runs;
    const CopyOptions o = copy_schema().decode_or_throw(ctx.project->stage_section("copy"), ctx.project->file);
    for (const auto& s : ctx.project->scans) {
      ctx.cancel->check();
      if (o.fail) throw StageError("copy", "asked to fail on " + s.name);
      atomic_write_text(ctx.workspace->file("copy", s.name + ".txt"), read_text_file(s.path) + o.suffix);
    }
    ctx.summary.push_back(std::to_string(ctx.project->scans.size()) + " copies");
  }
  mutable int runs = 0;

 private:
  std::string name_ = "copy";
};

class ConcatStage : public Stage {
 public:
  const std::string& name() const override { return name_; }
  const SectionSchema& schema() const override { return concat_schema(); }
  std::vector<std::string> inputs(const Project& p, const Workspace& ws) const override {
    return CopyStage().outputs(p, ws);
  }
  std::vector<std::string> outputs(const Project&, const Workspace& ws) const override {
    return {ws.file("concat", "all.txt")};
  }
  void check(const Project&, IssueList*) const override {}
  void run(StageContext& ctx) const override {
    ++runs;
    const ConcatOptions o = concat_schema().decode_or_throw(ctx.project->stage_section("concat"), ctx.project->file);
    std::string all;
    for (int r = 0; r < o.repeat; ++r)
      for (const auto& f : inputs(*ctx.project, *ctx.workspace)) all += read_text_file(f);
    atomic_write_text(ctx.workspace->file("concat", "all.txt"), all);
  }
  mutable int runs = 0;

 private:
  std::string name_ = "concat";
};

class RunnerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::scratch_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    for (const char* n : {"a", "b"}) {
      const std::string path = dir_ + "/" + n + ".xyz";
      atomic_write_text(path, std::string("0 0 ") + n + "\n");
      project_.scans.push_back(ScanEntry{n, path, std::nullopt});
    }
    project_.file = dir_ + "/project.yaml";
    project_.directory = dir_;
    project_.name = "test";
    project_.workspace = dir_ + "/work";
    project_.stages = YAML::Load("{copy: {suffix: '!'}, concat: {repeat: 1}}");
    stages_ = {&copy_, &concat_};
  }

  RunReport run(const RunOptions& options = {}) {
    return run_pipeline(project_, stages_, options, nullptr, &cancel_, nullptr);
  }
  std::string ws(const std::string& rel) const { return project_.workspace + "/" + rel; }

  std::string dir_;
  Project project_;
  CopyStage copy_;
  ConcatStage concat_;
  std::vector<const Stage*> stages_;
  CancelToken cancel_;
};

TEST_F(RunnerTest, SecondRunRunsNothing) {
  RunReport first = run();
  EXPECT_EQ(first.ran, 2);
  EXPECT_EQ(read_text_file(ws("concat/all.txt")), "0 0 a\n!0 0 b\n!");
  RunReport second = run();
  EXPECT_EQ(second.ran, 0);
  EXPECT_EQ(second.skipped, 2);
  EXPECT_EQ(copy_.runs, 1);
  EXPECT_EQ(concat_.runs, 1);
}

TEST_F(RunnerTest, ChangedOptionRerunsStageAndWhatFollows) {
  run();
  project_.stages["copy"]["suffix"] = "?";
  RunReport r = run();
  EXPECT_EQ(r.ran, 2);
  EXPECT_EQ(read_text_file(ws("concat/all.txt")), "0 0 a\n?0 0 b\n?");
}

TEST_F(RunnerTest, SpelledOutDefaultIsNotAChange) {
  run();
  project_.stages = YAML::Load("{concat: {repeat: 1}}");  // copy's suffix '!' is its default
  EXPECT_EQ(run().ran, 0);
}

TEST_F(RunnerTest, DownstreamOptionRerunsOnlyDownstream) {
  run();
  project_.stages["concat"]["repeat"] = 2;
  RunReport r = run();
  EXPECT_EQ(r.ran, 1);
  EXPECT_EQ(copy_.runs, 1);
  EXPECT_EQ(concat_.runs, 2);
}

TEST_F(RunnerTest, DeletedOutputRecreatesJustThatStage) {
  run();
  fs::remove(ws("copy/b.txt"));
  RunReport r = run();
  // copy re-makes b.txt with the same bytes, so concat's inputs are unchanged.
  EXPECT_EQ(r.ran, 1);
  EXPECT_EQ(copy_.runs, 2);
  EXPECT_EQ(concat_.runs, 1);
  EXPECT_TRUE(file_exists(ws("copy/b.txt")));
}

TEST_F(RunnerTest, ModifiedOutputIsNotTrusted) {
  run();
  atomic_write_text(ws("concat/all.txt"), "edited by hand");
  const auto statuses = stage_statuses(project_, stages_, read_manifest(ws("manifest.yaml")));
  EXPECT_EQ(statuses[1].state, StageState::kStale);
  EXPECT_EQ(statuses[1].reason, "output modified: concat/all.txt");
  EXPECT_EQ(run().ran, 1);
}

TEST_F(RunnerTest, ChangedScanContentRerunsEverything) {
  run();
  atomic_write_text(project_.scans[0].path, "1 1 1\n");
  const auto statuses = stage_statuses(project_, stages_, read_manifest(ws("manifest.yaml")));
  EXPECT_EQ(statuses[0].state, StageState::kStale);
  EXPECT_NE(statuses[0].reason.find("input changed"), std::string::npos) << statuses[0].reason;
  // concat's own record still matches: it waits on copy, and reruns because copy's bytes change.
  EXPECT_EQ(statuses[1].state, StageState::kWaiting);
  EXPECT_EQ(statuses[1].reason, "on copy: reruns only if its outputs change");
  EXPECT_EQ(run().ran, 2);
}

TEST_F(RunnerTest, WaitingStageIsNotRerunWhenTheEarlierOutputsStayTheSame) {
  run();
  // copy's record from another program version: copy must run, concat's own record matches.
  Manifest m = read_manifest(ws("manifest.yaml"));
  m.stages["copy"].version = "0.0.1";
  write_manifest(ws("manifest.yaml"), m);
  const auto statuses = stage_statuses(project_, stages_, read_manifest(ws("manifest.yaml")));
  EXPECT_EQ(statuses[0].state, StageState::kStale);
  EXPECT_EQ(statuses[1].state, StageState::kWaiting);
  EXPECT_EQ(run().ran, 1);  // what status promised: copy certainly, concat only if copy's bytes moved
}

TEST_F(RunnerTest, MovedProjectIsUpToDate) {
  run();
  const std::string moved = dir_ + "-moved";
  fs::remove_all(moved);
  fs::copy(dir_, moved, fs::copy_options::recursive);
  Project p = project_;
  p.file = moved + "/project.yaml";
  p.directory = moved;
  p.workspace = moved + "/work";
  for (auto& s : p.scans) s.path = moved + "/" + s.name + ".xyz";
  for (const auto& s : stage_statuses(p, stages_, read_manifest(p.workspace + "/manifest.yaml"))) {
    EXPECT_EQ(s.state, StageState::kDone) << s.stage->name() << ": " << s.reason;
  }
  // A scan's content still counts, wherever it lives.
  atomic_write_text(p.scans[1].path, "9 9 9\n");
  EXPECT_EQ(stage_statuses(p, stages_, read_manifest(p.workspace + "/manifest.yaml"))[0].reason,
            "input changed: scan:b");
}

TEST_F(RunnerTest, ChangedPriorPoseIsAConfigChange) {
  run();
  project_.scans[1].initial_pose = Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0.5));
  EXPECT_EQ(stage_statuses(project_, stages_, read_manifest(ws("manifest.yaml")))[0].reason, "config changed");
  EXPECT_EQ(run().ran, 1);
}

TEST_F(RunnerTest, CutManifestIsDamagedAndEverythingReruns) {
  run();
  const std::string text = read_text_file(ws("manifest.yaml"));
  atomic_write_text(ws("manifest.yaml"), text.substr(0, text.size() * 2 / 3));
  const Manifest m = read_manifest(ws("manifest.yaml"));
  EXPECT_NE(m.damaged.find("cut short"), std::string::npos) << m.damaged;
  EXPECT_TRUE(m.stages.empty());
  std::vector<std::string> notes;
  const auto events = [&](const RunnerEvent& e) {
    if (e.kind == RunnerEvent::kNote) notes.push_back(e.reason);
  };
  EXPECT_EQ(run_pipeline(project_, stages_, {}, nullptr, &cancel_, events).ran, 2);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("is damaged"), std::string::npos) << notes[0];
  EXPECT_TRUE(read_manifest(ws("manifest.yaml")).damaged.empty());
  atomic_write_text(ws("manifest.yaml"), "scan2mesh_manifest: 1\nstages: [unclosed\n");
  EXPECT_NE(read_manifest(ws("manifest.yaml")).damaged.find("not valid YAML"), std::string::npos);
}

RunOptions forced() {
  RunOptions o;
  o.force = true;
  return o;
}

// A child process holds the workspace lock until it is killed.
class LockHolder {
 public:
  LockHolder(const std::string& workspace, WorkspaceLock::Mode mode) {
    int fds[2];
    if (::pipe(fds) != 0) throw std::runtime_error("pipe");
    pid_ = ::fork();
    if (pid_ == 0) {
      ::close(fds[0]);
      try {
        const WorkspaceLock lock(workspace, mode);
        const char ok = 'y';
        (void)!::write(fds[1], &ok, 1);
        ::pause();
      } catch (...) {
      }
      ::_exit(0);
    }
    ::close(fds[1]);
    char c = 0;
    (void)!::read(fds[0], &c, 1);
    ::close(fds[0]);
    held_ = c == 'y';
  }
  ~LockHolder() {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  pid_t pid() const { return pid_; }
  bool held() const { return held_; }

 private:
  pid_t pid_ = -1;
  bool held_ = false;
};

TEST_F(RunnerTest, SecondWriterIsRefusedNamingTheHolder) {
  run();
  const std::string before = read_text_file(ws("manifest.yaml"));
  {
    LockHolder writer(project_.workspace, WorkspaceLock::Mode::kExclusive);
    ASSERT_TRUE(writer.held());
    try {
      run(forced());
      FAIL() << "a second writer ran";
    } catch (const WorkspaceBusy& e) {
      EXPECT_EQ(e.pid(), writer.pid());
      EXPECT_TRUE(e.writer());
      EXPECT_NE(std::string(e.what()).find("in use by process " + std::to_string(writer.pid())), std::string::npos);
    }
    EXPECT_THROW(WorkspaceLock(project_.workspace, WorkspaceLock::Mode::kShared), WorkspaceBusy);
    bool is_writer = false;
    EXPECT_EQ(WorkspaceLock::holder(project_.workspace, WorkspaceLock::Mode::kShared, &is_writer), writer.pid());
    EXPECT_TRUE(is_writer);
  }
  EXPECT_EQ(read_text_file(ws("manifest.yaml")), before);  // the refused run touched nothing
  {
    // Readers share the lock; a writer is refused while one reads.
    LockHolder reader(project_.workspace, WorkspaceLock::Mode::kShared);
    ASSERT_TRUE(reader.held());
    EXPECT_NO_THROW(WorkspaceLock(project_.workspace, WorkspaceLock::Mode::kShared));
    try {
      run();
      FAIL() << "a writer ran beside a reader";
    } catch (const WorkspaceBusy& e) {
      EXPECT_EQ(e.pid(), reader.pid());
      EXPECT_FALSE(e.writer());
    }
  }
  // The kernel dropped the killed holders' locks.
  EXPECT_EQ(WorkspaceLock::holder(project_.workspace, WorkspaceLock::Mode::kExclusive), 0);
  EXPECT_EQ(run(forced()).ran, 2);
}

TEST_F(RunnerTest, TemporaryOfALiveWriterIsKept) {
  run();
  LockHolder other(dir_ + "/elsewhere", WorkspaceLock::Mode::kExclusive);  // any live process
  const std::string live = ws("copy/a.txt") + kTempMarker + "." + std::to_string(other.pid());
  atomic_write_text(live, "being written");
  EXPECT_EQ(remove_temporaries(project_.workspace), 0);
  EXPECT_TRUE(file_exists(live));
}

TEST_F(RunnerTest, OtherProgramVersionIsStale) {
  run();
  Manifest m = read_manifest(ws("manifest.yaml"));
  m.stages["copy"].version = "0.0.0-old";
  write_manifest(ws("manifest.yaml"), m);
  const auto statuses = stage_statuses(project_, stages_, read_manifest(ws("manifest.yaml")));
  EXPECT_EQ(statuses[0].reason, std::string("program version changed (0.0.0-old -> ") + kVersion + ")");
}

TEST_F(RunnerTest, OnlyRefusesStaleInput) {
  run();
  project_.stages["copy"]["suffix"] = "?";
  RunOptions only;
  only.only = "concat";
  EXPECT_THROW(run(only), StageError);
  EXPECT_EQ(concat_.runs, 1);
  only.only = "copy";
  EXPECT_EQ(run(only).ran, 1);
  EXPECT_EQ(concat_.runs, 1);
}

TEST_F(RunnerTest, OnlyRunsTheStageEvenWhenUpToDate) {
  run();
  RunOptions only;
  only.only = "concat";
  EXPECT_EQ(run(only).ran, 1);
  EXPECT_EQ(copy_.runs, 1);
  EXPECT_EQ(concat_.runs, 2);
}

TEST_F(RunnerTest, FromAndUntilSelectStages) {
  RunOptions until;
  until.until = "copy";
  EXPECT_EQ(run(until).ran, 1);
  EXPECT_FALSE(file_exists(ws("concat/all.txt")));
  EXPECT_EQ(run().ran, 1);  // concat still missing
  RunOptions from;
  from.from = "concat";
  EXPECT_EQ(run(from).ran, 1);
  EXPECT_EQ(copy_.runs, 1);
  EXPECT_EQ(concat_.runs, 2);
  RunOptions force;
  force.force = true;
  EXPECT_EQ(run(force).ran, 2);
  RunOptions unknown;
  unknown.from = "surface";
  EXPECT_THROW(run(unknown), UsageError);
}

TEST_F(RunnerTest, FailureIsRecordedAndRetried) {
  project_.stages["copy"]["fail"] = true;
  RunReport r = run();
  EXPECT_TRUE(r.failed);
  EXPECT_EQ(concat_.runs, 0);
  const Manifest m = read_manifest(ws("manifest.yaml"));
  ASSERT_NE(m.find("copy"), nullptr);
  EXPECT_EQ(m.find("copy")->status, RecordStatus::kFailed);
  EXPECT_EQ(m.find("copy")->message, "asked to fail on a");
  EXPECT_FALSE(file_exists(ws("copy/a.txt")));
  const auto statuses = stage_statuses(project_, stages_, m);
  EXPECT_EQ(statuses[0].state, StageState::kFailed);
  project_.stages["copy"]["fail"] = false;
  EXPECT_EQ(run().ran, 2);
}

TEST_F(RunnerTest, CancelledRunIsNotTrusted) {
  cancel_.request();
  RunReport r = run();
  EXPECT_TRUE(r.cancelled);
  EXPECT_EQ(read_manifest(ws("manifest.yaml")).find("copy")->message, "interrupted by the user");
  CancelToken fresh;
  EXPECT_EQ(run_pipeline(project_, stages_, {}, nullptr, &fresh, nullptr).ran, 2);
}

TEST_F(RunnerTest, InterruptedStageRecordIsRerunAndTemporariesRemoved) {
  run();
  // What a SIGKILL in the middle of copy leaves: the "running" mark and a temporary file.
  Manifest m = read_manifest(ws("manifest.yaml"));
  m.stages["copy"].status = RecordStatus::kRunning;
  write_manifest(ws("manifest.yaml"), m);
  const std::string tmp = ws("copy/a.txt") + kTempMarker + ".999999999";  // above any pid_max: dead
  atomic_write_text(tmp, "half");
  EXPECT_EQ(stage_statuses(project_, stages_, read_manifest(ws("manifest.yaml")))[0].state, StageState::kRunning);
  EXPECT_EQ(run().ran, 1);  // copy re-made identical files; concat's inputs unchanged
  EXPECT_FALSE(file_exists(tmp));
}

TEST(ManifestTest, RoundTrip) {
  const std::string dir = test::scratch_dir("ManifestRoundTrip");
  Manifest m;
  m.project = "p";
  StageRecord r;
  r.status = RecordStatus::kDone;
  r.version = "1.2.3";
  r.config_digest = "abc";
  r.inputs = {{"/data/a.ply", "d1"}, {"/data/b.ply", "d2"}};
  r.outputs = {{"preprocess/a.ply", "d3"}};
  r.wall_seconds = 1.5;
  r.summary = {"2 scans"};
  r.metrics = YAML::Load("{points: 12}");
  m.stages["preprocess"] = r;
  write_manifest(dir + "/manifest.yaml", m);
  const Manifest back = read_manifest(dir + "/manifest.yaml");
  ASSERT_NE(back.find("preprocess"), nullptr);
  const StageRecord& b = *back.find("preprocess");
  EXPECT_EQ(b.inputs, r.inputs);
  EXPECT_EQ(b.outputs, r.outputs);
  EXPECT_EQ(b.version, "1.2.3");
  EXPECT_DOUBLE_EQ(b.wall_seconds, 1.5);
  EXPECT_EQ(b.summary, r.summary);
  EXPECT_EQ(b.metrics["points"].as<int>(), 12);
  atomic_write_text(dir + "/bad.yaml", "just: text\n");
  EXPECT_THROW(read_manifest(dir + "/bad.yaml"), IoError);
  EXPECT_TRUE(read_manifest(dir + "/missing.yaml").stages.empty());
}

}  // namespace
}  // namespace s2m
