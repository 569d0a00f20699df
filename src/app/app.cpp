#include "icepd/app/app.hpp"

#include "icepd/core/collective.hpp"
#include "icepd/core/provenance.hpp"
#include "icepd/core/simd.hpp"
#include "icepd/core/version.hpp"
#include "icepd/models/correspondence/kernels.hpp"
#include "icepd/run/checkpoint.hpp"
#include "icepd/run/output_dir.hpp"
#include "icepd/run/solver.hpp"
#include "icepd/run/stability.hpp"
#include "icepd/scene/scene.hpp"
#include "icepd/scene/scene_json.hpp"

#include <mpi.h>
#include <petscsys.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace icepd {

namespace {

// The exit statuses, as every subcommand's help lists them (docs/cli.md).
constexpr int kExitOk = 0, kExitFailure = 1, kExitInputError = 2;
static_assert(kExitUnstable == 3 && kExitCheckpointed == 75, "docs/cli.md lists 3 and 75");

const char* const kExitCodes =
    "exit status:\n"
    "  0   success\n"
    "  1   any other failure (a file system, MPI or PETSc error; an unreadable checkpoint)\n"
    "  2   input error: the command line, the scene file or a --set, the output directory,\n"
    "      the --restart argument, or (with --strict) a PETSc option that was never used\n"
    "  3   unstable: the stability guard stopped the run (evidence in OUT_DIR/guard.json)\n"
    "  75  checkpointed: stopped by SIGTERM or SIGUSR1 after writing a checkpoint; continue\n"
    "      with the same command and --restart latest (Slurm: requeue on 75)\n";

const char* const kSetHelp =
    "  --set KEY.PATH=VALUE   replace one scene value (YAML), e.g. --set lattice.spacing=0.005;\n"
    "                         list elements by index or, for named elements such as bodies,\n"
    "                         by name: --set bodies.pile.motion.velocity=[0.5,0,0]; repeatable,\n"
    "                         a later --set wins\n";

const char* const kPetscHelp =
    "PETSc options (one dash) go to PETSc, e.g. -ts_max_steps N, -ts_max_time T, -log_view.\n"
    "An option PETSc never used (a misspelling such as -ts_max_step) is reported as a warning\n"
    "naming it, or as an error with --strict.\n";

const char* const kStrictHelp =
    "  --strict               a PETSc option that was never used is an error (exit 2), not a\n"
    "                         warning\n";

std::string main_help() {
  return std::string(
             "usage: icepd COMMAND SCENE.yaml [options] [PETSc options]\n"
             "\n"
             "Peridynamic ice-structure interaction (docs/cli.md).\n"
             "\n"
             "commands:\n"
             "  run      run a scene and write its outputs to a directory\n"
             "  check    validate a scene, print the plan, time step, memory and a measured\n"
             "           run-time estimate; writes nothing\n"
             "  scene    print the resolved scene (every default filled in) as JSON; no MPI\n"
             "  version  print the version, git commit, build and library versions (also\n"
             "           --version)\n"
             "\n"
             "`icepd COMMAND --help` describes the options of one command.\n"
             "\n") +
         kExitCodes;
}

std::string run_help() {
  return std::string("usage: icepd run SCENE.yaml [options] [PETSc options]\n"
                     "       mpirun -n N icepd run SCENE.yaml [options] [PETSc options]\n"
                     "\n"
                     "Run a scene to its end time; write history.h5, fields.h5 + fields.xdmf,\n"
                     "run.json, scene.yaml and scene.json to the output directory.\n"
                     "\n"
                     "options:\n"
                     "  -o, --output DIR       output directory (default out/<scene name>); a\n"
                     "                         directory that holds a run is refused\n") +
         kSetHelp +
         "  --overwrite            replace the run already in the output directory\n"
         "  --restart FILE|latest  continue from a checkpoint file, or from the newest\n"
         "                         checkpoint in the output directory (any rank count)\n"
         "  --quiet                no plan report and no progress lines\n"
         "  --max-memory SIZE      refuse a scene whose estimated state per rank exceeds SIZE\n"
         "                         (bytes, or with K/M/G/T; default 80 % of this node's memory\n"
         "                         over its ranks)\n" +
         kStrictHelp + "  -h, --help             this text\n\n" + kPetscHelp + "\n" + kExitCodes;
}

std::string check_help() {
  return std::string("usage: icepd check SCENE.yaml [options] [PETSc options]\n"
                     "\n"
                     "Validate a scene and build the solver as a run would, print the points,\n"
                     "bonds, the plan, the time step, memory, then time a few real steps and\n"
                     "print the run-time estimate. Writes no files.\n"
                     "\n"
                     "options:\n") +
         kSetHelp + kStrictHelp + "  -h, --help             this text\n" +
         "  --restart FILE|latest  check the restart as run would (the checkpoint against the\n"
         "                         scene, its checksums, the output directory's history.h5 and\n"
         "                         fields.h5) and say where it would resume; the estimate is\n"
         "                         for the steps left after the checkpoint\n"
         "  -o DIR                 the output directory --restart looks in (default out/<name>)\n"
         "  --overwrite, --quiet: accepted and ignored, so a run's command line with run\n"
         "                         replaced by check checks it\n\n" +
         kPetscHelp + "\n" + kExitCodes;
}

std::string scene_help() {
  return std::string("usage: icepd scene SCENE.yaml [--set KEY.PATH=VALUE]...\n"
                     "\n"
                     "Validate a scene and print it resolved (every default filled in) as JSON,\n"
                     "the scene.json a run writes. No MPI, no PETSc, no files.\n"
                     "\n"
                     "options:\n") +
         kSetHelp + "  -h, --help             this text\n\n" + kExitCodes;
}

std::string version_help() {
  return std::string("usage: icepd --version (or icepd version)\n"
                     "\n"
                     "Print the version, the git commit it was built from (and whether the\n"
                     "checkout had changes), the build type, compiler, compile flags, the CPU\n"
                     "features compiled for and found, and the PETSc, HDF5, MPI and METIS\n"
                     "versions. run.json stores the same under \"provenance\".\n\n") +
         kExitCodes;
}

std::string help_for(const std::string& command) {
  if (command == "run") return run_help();
  if (command == "check") return check_help();
  if (command == "scene") return scene_help();
  if (command == "version") return version_help();
  return main_help();
}

struct Args {
  std::string command, scene, output, restart;
  std::vector<std::string> overrides;
  bool overwrite = false, quiet = false, strict = false, help = false;
  std::vector<std::string> ours; // our options as given, to name the ones a command refuses
  std::vector<char*> petsc;      // argv for PETSc: program name + options not ours
};

// Returns an empty string on success, else the error message.
std::string parse_args(int argc, char** argv, Args& a) {
  a.petsc.push_back(argv[0]);
  for (int k = 1; k < argc; ++k) {
    const std::string s = argv[k];
    const auto value = [&](const char* what) -> std::string {
      if (k + 1 >= argc) throw std::string("option ") + s + " expects " + what;
      return argv[++k];
    };
    try {
      if (s == "--version" || s == "-V") {
        a.command = "version";
      } else if (s == "--help" || s == "-h") {
        a.help = true;
      } else if (s == "-o" || s == "--output") {
        a.output = value("a directory");
        if (a.output.empty()) return "option " + s + " expects a directory, found ''";
        a.ours.push_back("-o");
      } else if (s == "--set") {
        a.overrides.push_back(value("key.path=value"));
      } else if (s.rfind("--set=", 0) == 0) {
        a.overrides.push_back(s.substr(6));
      } else if (s == "--restart") {
        a.restart = value("a checkpoint file or 'latest'");
        a.ours.push_back("--restart");
      } else if (s == "--max-memory") { // read by the Solver's resource plan
        setenv("ICEPD_MAX_MEMORY", value("a size such as 8G").c_str(), 1);
        a.ours.push_back("--max-memory");
      } else if (s == "--overwrite") {
        a.overwrite = true;
        a.ours.push_back(s);
      } else if (s == "--quiet") {
        a.quiet = true;
        a.ours.push_back(s);
      } else if (s == "--strict") {
        a.strict = true;
        a.ours.push_back(s);
      } else if (s[0] == '-' && s.size() > 1 && s[1] != '-') {
        a.petsc.push_back(argv[k]); // PETSc option and, if present, its value
        if (k + 1 < argc && argv[k + 1][0] != '-')
          a.petsc.push_back(argv[++k]);
        else if (k + 1 < argc && std::strlen(argv[k + 1]) > 1 &&
                 (std::isdigit(static_cast<unsigned char>(argv[k + 1][1])) ||
                  argv[k + 1][1] == '.'))
          a.petsc.push_back(argv[++k]); // negative number value
      } else if (s.rfind("--", 0) == 0) {
        return "unknown option '" + s + "'";
      } else if (a.command.empty()) {
        a.command = s;
      } else if (a.scene.empty()) {
        a.scene = s;
      } else {
        return "unexpected argument '" + s + "'";
      }
    } catch (const std::string& e) {
      return e;
    }
  }
  a.petsc.push_back(nullptr);
  if (a.command == "help") { // `icepd help [COMMAND]`
    a.help = true;
    a.command = a.scene;
    a.scene.clear();
  }
  if (a.help) return "";
  if (a.command == "version") return "";
  if (a.command != "run" && a.command != "check" && a.command != "scene")
    return a.command.empty() ? "no command given" : "unknown command '" + a.command + "'";
  if (a.scene.empty()) return "'" + a.command + "' needs a scene file";
  const bool has_petsc = a.petsc.size() > 2;
  if (a.command == "scene" && (!a.ours.empty() || has_petsc))
    return "'scene' takes a scene file and --set overrides only, not '" +
           (a.ours.empty() ? std::string(a.petsc[1]) : a.ours.front()) + "'";
  if (!a.restart.empty() && a.overwrite)
    return "--restart continues a run and --overwrite replaces it: give one of them";
  return "";
}

// This process's rank under an MPI launcher, read from the launcher's environment: the
// command line is checked before MPI starts, and its error must be printed once, not once per
// rank. 0 when no launcher variable is set (a plain `icepd ...`).
int launcher_rank() {
  for (const char* name : {"OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK", "SLURM_PROCID"})
    if (const char* v = std::getenv(name); v && *v) return std::atoi(v);
  return 0;
}

// The files PETSc would read for -options_file / -options_file_yaml (on the command line or in
// PETSC_OPTIONS), checked before PetscInitialize: PETSc refuses a missing one inside its own
// initialization, on every rank, with its error block and exit 1. Returns the problem of the
// first bad one as an input error ("" = none): missing, not a regular file, or unreadable.
std::string options_file_problem(const std::vector<char*>& petsc_argv) {
  std::vector<std::string> words;
  for (const char* w : petsc_argv)
    if (w) words.emplace_back(w);
  if (const char* env = std::getenv("PETSC_OPTIONS"); env && *env) {
    std::istringstream in(env);
    for (std::string w; in >> w;) words.push_back(w);
  }
  for (std::size_t k = 1; k < words.size(); ++k) {
    const std::string& option = words[k];
    if (option != "-options_file" && option != "-options_file_yaml") continue;
    if (k + 1 >= words.size() || words[k + 1].empty() || words[k + 1][0] == '-')
      return "PETSc option " + option + " expects a file";
    const std::string& path = words[k + 1];
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0)
      return "PETSc option " + option + " '" + path + "': " + std::strerror(errno);
    if (!S_ISREG(st.st_mode))
      return "PETSc option " + option + " '" + path +
             "': " + (S_ISDIR(st.st_mode) ? "is a directory" : "is not a regular file") +
             ", expected an options file";
    if (::access(path.c_str(), R_OK) != 0)
      return "PETSc option " + option + " '" + path + "': cannot be read: " + std::strerror(errno);
  }
  return "";
}

// One prefix per line: messages from below may carry their own "icepd: " (or "error: ").
std::string without_prefix(std::string message) {
  for (bool again = true; again;) {
    again = false;
    for (std::string_view p : {"icepd: ", "error: "})
      if (message.rfind(p, 0) == 0) {
        message.erase(0, p.size());
        again = true;
      }
  }
  return message;
}

void print_error(const std::string& message) {
  std::fprintf(stderr, "icepd: error: %s\n", without_prefix(message).c_str());
  std::fflush(stderr);
}

// The PETSc options given on the command line (or in PETSC_OPTIONS) that nothing has read so
// far, as "-name value" (PETSc's options-left facility; the same on every rank).
std::vector<std::string> unused_petsc_options() {
  // Read only at PetscFinalize, so not yet used when this is asked; mark them used.
  for (const char* late : {"-options_left", "-malloc_dump", "-malloc_view", "-memory_view",
                           "-objects_dump", "-log_view", "-check_pointer_intensity"}) {
    PetscBool set = PETSC_FALSE;
    PetscOptionsHasName(nullptr, nullptr, late, &set);
  }
  PetscInt n = 0;
  char** names = nullptr;
  char** values = nullptr;
  std::vector<std::string> left;
  if (PetscOptionsLeftGet(nullptr, &n, &names, &values) != 0) return left;
  for (PetscInt k = 0; k < n; ++k) {
    std::string option(1, '-'); // appended, not "-" + name: GCC 12's -Wrestrict misfires on that
    option += names[k];
    if (values[k] && *values[k]) option.append(1, ' ').append(values[k]);
    left.push_back(option);
  }
  PetscOptionsLeftRestore(nullptr, &n, &names, &values);
  return left;
}

// After the solver is built (TSSetFromOptions has read the time stepper's options) and the
// guard's options are read: a warning naming every unused option, an InputError with --strict.
void report_unused_petsc_options(int rank, bool strict) {
  (void)GuardSettings::from_options(); // read by the run later; mark them used now
  const std::vector<std::string> left = unused_petsc_options();
  if (left.empty()) return;
  std::string list;
  for (const auto& o : left) list += (list.empty() ? "'" : ", '") + o + "'";
  const std::string what = std::string(left.size() == 1 ? "PETSc option " : "PETSc options ") +
                           list + (left.size() == 1 ? " was" : " were") +
                           " given but never used (misspelt, or not one this run reads)";
  if (strict) throw InputError(what + " (--strict)");
  if (rank == 0) {
    std::fprintf(stderr, "icepd: warning: %s\n", what.c_str());
    std::fflush(stderr);
  }
}

// Which form of the bond kernels this process runs: the decisions PmbTerm, LpsTerm (core/simd.hpp
// vector_kernels_allowed) and CorrespondenceTerm (corr::vector_forms) take, said in words.
std::string kernel_set() {
  if (kernel_path() == KernelPath::Scalar) return "scalar (ICEPD_KERNELS=scalar)";
#if defined(ICEPD_SIMD_AVX512)
  return "AVX-512 (PMB, LPS and correspondence; compiled for this CPU type: " ICEPD_CPU_FLAGS ")";
#else
  const corr::VectorForms* forms = corr::vector_forms();
  const std::string pmb_lps = "scalar for PMB and LPS (their AVX-512 forms need -DICEPD_NATIVE=ON "
                              "on an AVX-512 machine)";
  if (forms && std::string(forms->name) == "AVX-512")
    return "AVX-512 for correspondence (chosen at run time: this CPU has AVX-512F/BW/VL), " +
           pmb_lps;
  if (forms)
    return "AVX2 for correspondence (the AVX-512 forms' lane arithmetic in 4-lane halves, the "
           "same bits; this CPU has no AVX-512F/BW/VL or the build has no AVX-512 forms), " +
           pmb_lps;
  return "scalar (no vector kernels in this build: " +
         std::string(*ICEPD_CPU_FLAGS ? ICEPD_CPU_FLAGS : "the compiler's default target") +
         " has neither AVX-512F/BW/VL nor AVX2 with FMA)";
#endif
}

} // namespace

int main_entry(int argc, char** argv) {
  record_command_line(argc, argv);
  Args args;
  const std::string arg_error = parse_args(argc, argv, args);
  if (args.help) {
    if (launcher_rank() == 0) std::fputs(help_for(args.command).c_str(), stdout);
    return kExitOk;
  }
  if (args.command == "version" && arg_error.empty()) {
    if (launcher_rank() == 0) std::fputs(version_text().c_str(), stdout);
    return kExitOk;
  }
  if (!arg_error.empty()) {
    if (launcher_rank() == 0) { // one line, as every icepd error
      const bool known = args.command == "run" || args.command == "check" ||
                         args.command == "scene" || args.command == "version";
      print_error(arg_error + " (icepd " + (known ? args.command + " " : std::string()) +
                  "--help lists the options)");
    }
    return kExitInputError;
  }
  if (args.command == "scene") { // no MPI, no PETSc: the resolved scene on stdout, nothing else
    try {
      const std::string text = scene_json_text(load_scene(args.scene, args.overrides));
      std::fwrite(text.data(), 1, text.size(), stdout);
      return std::fflush(stdout) == 0 ? kExitOk : kExitFailure;
    } catch (const InputError& e) {
      if (launcher_rank() == 0) print_error(e.what());
      return kExitInputError;
    }
  }
  // Before MPI starts, so printed once per job (the launcher rank) and nothing is touched.
  if (const std::string bad = options_file_problem(args.petsc); !bad.empty()) {
    if (launcher_rank() == 0) print_error(bad);
    return kExitInputError;
  }
  int pargc = static_cast<int>(args.petsc.size()) - 1;
  char** pargv = args.petsc.data();
  if (PetscInitialize(&pargc, &pargv, nullptr, nullptr) != 0) return kExitFailure;
  int rank = 0;
  MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
  record_run_context(PETSC_COMM_WORLD);
  int status = kExitOk;
  try {
    const Scene scene = load_scene(args.scene, args.overrides);
    const std::string output_dir = args.output.empty() ? "out/" + scene.name : args.output;
    std::string restart_file; // --restart's checkpoint ('latest' resolved in output_dir)
    // Refused before the set-up, which can take minutes. check honours --restart (and only
    // looks), so its other output-directory options stay ignored.
    if (args.command == "run" || !args.restart.empty()) {
      if (!args.restart.empty())
        restart_file = resolve_restart(PETSC_COMM_WORLD, args.restart, output_dir);
      refuse_output_dir_early(PETSC_COMM_WORLD, output_dir, args.overwrite, !args.restart.empty());
    }
    Solver solver(PETSC_COMM_WORLD, scene);
    report_unused_petsc_options(rank, args.strict);
    std::ostringstream report;
    solver.report(report);
    report << "kernels      " << kernel_set() << "\n";
    if (args.command == "run") // its progress lines measure ms/step and the ETA as it goes
      report << "estimate     see the progress lines' ETA\n";
    if (rank == 0 && (args.command == "check" || !args.quiet))
      std::cout << report.str() << std::flush;
    if (args.command == "check" && !restart_file.empty()) {
      const std::string line = solver.check_restart(output_dir, restart_file);
      if (rank == 0) std::cout << line << std::flush;
    }
    if (args.command == "check") { // measured after the Plan is out: this takes a moment
      std::ostringstream estimate;
      solver.report_estimate(estimate, solver.measure_steps());
      if (rank == 0) std::cout << estimate.str() << std::flush;
    }
    if (args.command == "run") {
      RunOptions opt;
      opt.output_dir = output_dir;
      opt.overwrite = args.overwrite;
      opt.quiet = args.quiet;
      opt.restart = restart_file;
      const RunResult r = solver.run(opt);
      if (r.interrupted) {
        if (rank == 0)
          std::printf("icepd: stopped by %s at step %ld (t = %.6g s); state saved in %s\n"
                      "icepd: continue with (any rank count): %s\n",
                      describe_stop(r.stop_signal).c_str(), r.steps, r.time, r.checkpoint.c_str(),
                      continue_command(argc, argv, opt.output_dir).c_str());
        std::fflush(stdout);
        status = kExitCheckpointed;
      } else if (rank == 0)
        std::printf("icepd: done: %ld steps, t = %.6g s, wall %.3f s, %.3g bond updates/s; "
                    "outputs in %s\n",
                    r.steps, r.time, r.wall_time_s, r.bond_updates_per_s, opt.output_dir.c_str());
    }
  } catch (const InputError& e) { // collective: every rank holds the same message
    if (rank == 0) print_error(e.what());
    status = kExitInputError;
  } catch (const StabilityError& e) { // collective: every rank holds the same message
    if (rank == 0) print_error(e.what());
    status = kExitUnstable;
  } catch (const CollectiveError& e) { // every rank holds the same message
    if (rank == 0) print_error(e.what());
    status = kExitFailure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "icepd: error (rank %d): %s\n", rank, without_prefix(e.what()).c_str());
    std::fflush(stderr);
    MPI_Abort(PETSC_COMM_WORLD, kExitFailure);
  }
  if (status != 0) leave_if_hdf5_cannot_shut_down(PETSC_COMM_WORLD, status);
  PetscFinalize();
  return status;
}

} // namespace icepd
