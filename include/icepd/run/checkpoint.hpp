// Checkpoint and restart: periodic and signal-triggered restart files written with parallel
// HDF5 in a partition-independent layout (scene-id order), atomically (tmp, fsync, rename), and
// the restart path that loads one into a run on any rank count. Layout and guarantees:
// docs/reliability.md.
#pragma once

#include "icepd/run/energy_ledger.hpp"
#include "icepd/run/run_state.hpp"
#include "icepd/scene/scene.hpp"

#include <mpi.h>
#include <petscts.h>

#include <memory>
#include <string>
#include <vector>

namespace icepd {

class HistoryWriter;

// What a checkpoint saves and restores: the state (u, v, Domain::bond_intact), the terms' and
// the ledger's state, and the time stepper's step and time.
struct CheckpointTarget {
  RunState& state;
  const Terms& terms;
  EnergyLedger& ledger;
  TS ts;
  double dt = 0.0; // the run's (a checkpoint continues only with the dt it was written with)
};

// Exit status of `icepd run` when a signal stopped it after writing a checkpoint (EX_TEMPFAIL:
// "try again"; continue with --restart latest).
constexpr int kExitCheckpointed = 75;

// What a checkpoint holds besides the per-point and per-bond state.
struct CheckpointInfo {
  std::string path;
  long step = 0;
  double time = 0.0;
  double dt = 0.0;
  long history_rows = 0; // history rows written before this step's sample
  long points = 0;
  long bonds = 0;
  std::string scene_yaml; // effective scene of the run that wrote it
  std::string scene_json; // its resolved scene (scene_json.hpp); empty in older checkpoints
};

// Step number encoded in a file name "checkpoint-<step>.h5", or -1 if the name is not one.
long checkpoint_step_of(const std::string& file_name);
// The newest complete checkpoint in dir ("" if none). Temporary files are never returned.
std::string latest_checkpoint(const std::string& dir);
// Resolve the --restart argument: "latest" means the newest checkpoint in output_dir. Throws
// InputError (one line) if there is none or the file does not exist.
// Collective: rank 0 decides, every rank gets the same path or the same error.
std::string resolve_restart(MPI_Comm comm, const std::string& argument,
                            const std::string& output_dir);

// Empty if the checkpoint `written` (its scene_json, or for older checkpoints its scene_yaml
// parsed and resolved) may be continued by `scene`, else the reason: every differing key with
// both resolved values (restart_conflicts, scene_json.hpp). Only description, time.end_time,
// time.steps, output.* and checkpoint.* may differ. Throws InputError if the stored scene
// cannot be read.
std::string scene_difference(const CheckpointInfo& written, const Scene& scene);

// Collective: write the run's current state as <dir>/checkpoint-<step>.h5 (atomically) and
// delete all but the newest `keep` checkpoints. history_rows: meaningful on rank 0.
std::string write_checkpoint(const CheckpointTarget& run, const std::string& dir, long history_rows,
                             long keep);

// Collective: load a checkpoint into the run (u, v, bond_intact, step, time) after checking
// that it belongs to this scene; calls every term's on_restart. Throws InputError on mismatch.
CheckpointInfo load_checkpoint(const CheckpointTarget& run, const std::string& path);

// Rank 0, after load_checkpoint and before anything in dir is opened for writing: why the
// rows of dir/history.h5 that restart_history would keep are not the rows the checkpoint
// expects ("" = they are), so a refused restart leaves history.h5 untouched.
std::string restart_history_problem(const CheckpointInfo& info, const std::string& dir);

// Rank 0, like restart_history_problem: why dir/fields.h5 cannot be continued ("" = it can):
// not an HDF5 file, damaged (its metadata cannot be read), or /position is not (points, 3).
std::string restart_fields_problem(const std::string& dir, long points);

// Collective, after load_checkpoint: drop the history rows sampled at or after the checkpoint
// step (the restarted run samples them again) and check the rows left match the checkpoint.
void restart_history(MPI_Comm comm, const CheckpointInfo& info, HistoryWriter& history);

// "SIGTERM", "SIGUSR1", ...
std::string describe_stop(int signal_number);

// Run-time side: signal handlers, the schedule (every N steps / T minutes / on signal) and the
// stop request, attached to the run's TS as a post-step hook. Collective to construct.
class CheckpointSchedule {
public:
  CheckpointSchedule(const CheckpointTarget& run, const std::string& dir, HistoryWriter* history,
                     bool quiet);
  ~CheckpointSchedule();
  CheckpointSchedule(const CheckpointSchedule&) = delete;
  CheckpointSchedule& operator=(const CheckpointSchedule&) = delete;

  // Called after every completed step (collective): writes a checkpoint when one is due and
  // stops the TS after a signal.
  void after_step(long step, double time);
  bool stopped() const { return stopped_; }
  MPI_Comm comm() const { return run_.state.domain().comm; }
  int stop_signal() const { return stop_signal_; }
  const std::string& last_checkpoint() const { return last_path_; }

private:
  CheckpointTarget run_;
  std::string dir_;
  HistoryWriter* history_;
  bool quiet_;
  double last_wall_ = 0.0;
  bool stopped_ = false;
  int stop_signal_ = 0;
  std::string last_path_;
  long stall_step_ = -1; // test hook ICEPD_TEST_STALL_AT_STEP
};

// Install SIGTERM/SIGUSR1 handlers that only set a flag (restored by the destructor).
class SignalFlag {
public:
  SignalFlag();
  ~SignalFlag();
  SignalFlag(const SignalFlag&) = delete;
  SignalFlag& operator=(const SignalFlag&) = delete;
  // Signal number received so far (0 = none). Local, async-signal-safe read.
  static int pending();
  static void clear();
  // After a stop request: the flag handlers stay installed until the process exits (through
  // PetscFinalize), so a repeated SIGTERM/SIGUSR1 cannot kill a run that has checkpointed.
  static void keep_until_exit();
};

// The command line that continues a run stopped by a signal: argv with --overwrite and any
// --restart removed, -o DIR made explicit, and "--restart latest" appended; shell-quoted.
std::string continue_command(int argc, char** argv, const std::string& output_dir);

} // namespace icepd
