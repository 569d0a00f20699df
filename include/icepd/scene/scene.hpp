// Scene: the validated, SI-unit description of one run, as read from a YAML file.
// Everything downstream (discretization, plan, solver, output) reads only this struct.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace icepd {

using Vec3 = std::array<double, 3>;

// Error in user input. what() is one line: "FILE:LINE: key 'a.b': expected X, found Y".
class InputError : public std::runtime_error {
public:
  InputError(const std::string& file, int line, const std::string& key, const std::string& message);
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
};

enum class ModelKind { PMB, LPS, Correspondence };
enum class FailureKind { None, CriticalStretch, EquivalentStrain };
enum class InfluenceKind { Constant, Inverse, Gaussian };
// Correspondence stress measure: Cauchy from C:E then P = J sigma F^-T (paper Eq. 5), or
// St. Venant-Kirchhoff P = F S with S = C:E.
enum class StressMeasure { Paper, StVenantKirchhoff };
enum class StabilizationKind { None, Littlewood, Silling2017, Wan2019 };
// Correspondence formulation: the point's F in the law (Silling et al. 2007, the paper), or the
// bond-level F_b = F + (eta - F xi) (x) xi / |xi|^2 with the energy averaged over the bonds
// (Breitzman & Dayal 2018), which has no zero-energy modes (docs/models.md).
enum class CorrespondenceFormulation { Point, BondLevel };
enum class Integrator { SymplecticEuler, VelocityVerlet };
enum class ShapeKind { Box, Cylinder };
enum class BoundaryKind { Fixed, Velocity };
enum class RegionKind { Box, Edges, All };
// Auto: the bond graph up to kBondGraphPartitionLimit points, the cell graph above
// (docs/architecture.md, "Partitioning": where the crossover lies).
enum class PartitionMethod { Auto, Points, Cells };
// Which points at distance exactly delta are in a family: inclusive |xi| <= delta (LAMMPS PERI,
// Peridigm), or exclusive |xi| < delta (the paper's Eq. 4). Either way with a relative
// tolerance of 1e-9 on |xi|^2, so rounding of the lattice positions never decides.
enum class FamilyRule { Inclusive, Exclusive };
inline constexpr long kBondGraphPartitionLimit = 200000;
// lattice.seed when the scene gives none: any fixed value, so a scene's jittered cloud is one
// cloud (docs/scene-format.md).
inline constexpr long kDefaultJitterSeed = 1;
enum class RigidRepresentation { Points, Analytic };

// What a broken bond still does: nothing (the paper), or resist compression as a PMB bond of
// the material's bulk modulus (crushed ice stays between the pile and the intact ice).
enum class BrokenBonds { None, Compression };

struct Failure {
  FailureKind kind = FailureKind::None;
  BrokenBonds broken_bonds = BrokenBonds::None;
  double critical_stretch = 0.0;           // s_c (dimensionless)
  double critical_equivalent_strain = 0.0; // E_cr (dimensionless), paper Eq. 9
  // G_c (J/m^2) when the scene gave fracture_energy instead of the critical value, which is then
  // derived from it (scene/fracture_energy.hpp); 0 when the critical value was given.
  double fracture_energy = 0.0;
  // Coefficient of normal restitution e of a two-point collision through a compressed broken
  // bond (broken_bonds: compression); 1 = the conservative spring, e < 1 adds a dashpot.
  double restitution = 1.0;
};

struct Stabilization {
  StabilizationKind kind = StabilizationKind::None;
  double coefficient = 0.0; // dimensionless; meaning depends on kind (docs/models.md)
};

struct Material {
  std::string name;
  ModelKind model = ModelKind::PMB;
  double density = 0.0;        // kg/m^3
  double youngs_modulus = 0.0; // Pa
  double poisson_ratio = 0.25; // PMB is fixed at 1/4 in 3D; bulk modulus k = E / (3 (1 - 2 nu))
  InfluenceKind influence = InfluenceKind::Constant;
  StressMeasure stress = StressMeasure::Paper;
  CorrespondenceFormulation formulation = CorrespondenceFormulation::Point;
  Failure failure;
  Stabilization stabilization;

  double bulk_modulus() const { return youngs_modulus / (3.0 * (1.0 - 2.0 * poisson_ratio)); }
  double shear_modulus() const { return youngs_modulus / (2.0 * (1.0 + poisson_ratio)); }
};

struct Shape {
  ShapeKind kind = ShapeKind::Box;
  Vec3 min{}, max{};                 // box corners (m)
  Vec3 base{};                       // cylinder: centre of its bottom disc (m)
  int axis = 2;                      // cylinder axis: 0 = x, 1 = y, 2 = z
  double radius = 0.0, length = 0.0; // cylinder (m)
};

// Prescribed rigid motion: velocity ramps linearly from 0 over ramp_time (0 = step start).
struct Motion {
  Vec3 velocity{};
  double ramp_time = 0.0;
};

struct Body {
  std::string name;
  std::string material; // empty for rigid bodies
  bool rigid = false;
  RigidRepresentation representation = RigidRepresentation::Points;
  Shape shape;
  Vec3 initial_velocity{}; // deformable bodies
  Motion motion;           // rigid bodies
};

// Sides for edge regions: index = 2 * axis + (0 for the min face, 1 for the max face).
enum Side { XMin = 0, XMax = 1, YMin = 2, YMax = 3, ZMin = 4, ZMax = 5 };

struct Region {
  RegionKind kind = RegionKind::All;
  Vec3 min{}, max{};      // box region (m), inclusive
  std::vector<int> sides; // edge region: list of Side
  int layers = 0;         // edge region: point layers counted from each side
};

struct Boundary {
  std::string name;
  std::string body;
  BoundaryKind kind = BoundaryKind::Fixed;
  Region region;
  Vec3 velocity{}; // Velocity kind (m/s)
};

struct ContactSettings {
  bool enabled = false;        // true when the scene has a rigid body, unless switched off
  double stiffness_factor = 5; // c_sh = stiffness_factor * c (paper Eq. 18)
  double radius_factor = 0.5;  // r_sh = radius_factor * dx (paper Eq. 20)
  double damping_ratio = 0.0;  // normal dashpot per touching pair, fraction of critical (not in
                               // the paper; 0 = off, docs/models.md "Contact")
};

struct TimeSettings {
  bool dt_auto = true;
  double dt = 0.0;            // s, when not auto
  double safety_factor = 0.8; // dt = safety_factor * governing limit when auto
  double end_time = 0.0;      // s; 0 = use steps
  long steps = 0;             // 0 = use end_time
  Integrator integrator = Integrator::SymplecticEuler;
  bool allow_unstable_dt = false; // expert opt-in: run a dt above the stable limit
};

struct OutputSettings {
  long history_every = 1; // steps between history samples
  long fields_every = 0;  // steps between field snapshots (0 = only the final state)
  std::vector<std::string> fields{"displacement", "velocity", "damage"};
  double progress_seconds = 5.0; // wall seconds between progress lines
};

// Periodic checkpoints (restart files); 0 switches a trigger off. SIGTERM/SIGUSR1 always
// checkpoint when the run has an output directory.
struct CheckpointSettings {
  long every_steps = 0;       // steps between checkpoints
  double every_minutes = 0.0; // wall-clock minutes between checkpoints
  long keep = 2;              // newest checkpoints kept in the output directory
};

struct Scene {
  std::string source_path; // file it was read from
  std::string name;
  std::string description;
  bool has_domain = false;
  Vec3 domain_min{}, domain_max{};
  double spacing = 0.0;        // dx (m)
  double horizon_factor = 3.0; // delta / dx
  FamilyRule family = FamilyRule::Inclusive;
  // Each point displaced from its lattice site by an offset uniform in [-a dx/2, a dx/2]^3,
  // a = jitter in [0, 1), from a hash of (jitter_seed, scene id, axis); 0 = the regular lattice
  // (domain/discretization.hpp).
  double jitter = 0.0;
  long jitter_seed = kDefaultJitterSeed;
  std::vector<Material> materials;
  std::vector<Body> bodies;
  std::vector<Boundary> boundaries;
  ContactSettings contact;
  TimeSettings time;
  OutputSettings output;
  CheckpointSettings checkpoint;
  PartitionMethod partition = PartitionMethod::Auto;
  std::string yaml_text; // the effective scene (after --set), stored in outputs
  // Line of each key path ("bodies.0.shape.min") in the source, for errors found after parsing.
  std::map<std::string, int> key_lines;

  double horizon() const { return horizon_factor * spacing; }
  const Material& material_of(const Body& body) const;
  // Throws InputError naming the file, the line of key_path (if known) and the message.
  [[noreturn]] void fail(const std::string& key_path, const std::string& message) const;
};

// The scene-file word of an enum value, exactly as the parser accepts it ("pmb", "svk",
// "critical_stretch", ...); axis 0/1/2 -> "x"/"y"/"z", Side -> "xmin", ... From the parser's
// own word tables, so the resolved scene (scene_json.hpp) spells them as the parser reads them.
std::string scene_word(ModelKind v);
std::string scene_word(FailureKind v);
std::string scene_word(InfluenceKind v);
std::string scene_word(StressMeasure v);
std::string scene_word(StabilizationKind v);
std::string scene_word(Integrator v);
std::string scene_word(ShapeKind v);
std::string scene_word(BoundaryKind v);
std::string scene_word(RegionKind v);
std::string scene_word(PartitionMethod v);
std::string scene_word(FamilyRule v);
std::string scene_word(RigidRepresentation v);
std::string scene_word(CorrespondenceFormulation v);
std::string scene_word(BrokenBonds v);
std::string axis_word(int axis);
std::string side_word(int side);

// Parse and validate a scene file. overrides are "key.path=value" pairs applied before
// validation (lists by index: "bodies.1.motion.velocity=[0.5,0,0]"). Throws InputError.
Scene load_scene(const std::string& path, const std::vector<std::string>& overrides = {});
// The largest step count a run may plan (PETSc's 32-bit PetscInt step counter).
inline constexpr long kMaxSteps = 2147483647;
// Why `time` with the step dt cannot be run ("" = it can): dt not a positive normal double,
// steps or end_time / dt beyond kMaxSteps, end_time shorter than one step. key is set to the
// scene key to blame (time.dt, time.steps, time.end_time).
std::string time_plan_problem(const TimeSettings& time, double dt, std::string& key);

// The largest scene file load_scene reads (a scene is a few KiB; anything near this is not one).
inline constexpr std::uintmax_t kMaxSceneFileBytes = 4u << 20;
// Same, from text (tests, fuzzing). source_name is used in messages.
Scene parse_scene(const std::string& text, const std::string& source_name,
                  const std::vector<std::string>& overrides = {});

} // namespace icepd
