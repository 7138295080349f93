// Scale-out through Snakemake (docs/scale-out.md): `scan2mesh workflow` writes a Snakefile whose
// rules call the stages' jobs, and `scan2mesh job plan` tells that Snakefile, each time it is
// read, which files every job reads and writes and how much it needs.
#pragma once

#include <string>
#include <vector>

#include "pipeline/stage/stage.h"

namespace s2m {

struct WorkflowOptions {
  std::string dir;      // where the Snakefile, its config and profiles go
  std::string program;  // the scan2mesh executable the rules call (absolute)
  std::string project;  // the project file (absolute)
  int shards = 0;       // shards per shardable stage; 0 = from the number of scans
  bool force = false;   // overwrite an existing Snakefile
};

// The shards a shardable stage is split into when none are asked for: about one per ten scans,
// at least 1, at most 64.
int default_shards(const Project& project);

// Writes DIR/Snakefile, DIR/config.yaml and DIR/profiles/{local,slurm}/config.yaml. Throws
// UsageError when DIR already holds a Snakefile and `force` is off, IoError when it cannot write.
// Returns the files written.
std::vector<std::string> write_workflow(const Project& project, const std::vector<const Stage*>& stages,
                                        const WorkflowOptions& options);

// The plan the Snakefile reads (YAML): per stage its inputs, outputs, config stamp, shards,
// threads, memory (MB) and run time (minutes). Each stamp (STAMPS/<stage>.digest) holds the
// stage's config digest and the program version, rewritten only when they change, so a changed
// option makes exactly that stage's job and the later ones older than their inputs.
std::string workflow_plan(const Project& project, const std::vector<const Stage*>& stages, int shards,
                          const std::string& stamps_dir);

}  // namespace s2m
