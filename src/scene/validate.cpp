// The plain tree validated into a Scene (validate.hpp), and the scene words of its enums: both
// read the same choice tables, which stay private to this file.
#include "validate.hpp"

#include "typed_access.hpp"

#include "icepd/scene/fracture_energy.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace icepd {

namespace scene_detail {

namespace {

const Choices<ModelKind> kModels{{"pmb", ModelKind::PMB},
                                 {"lps", ModelKind::LPS},
                                 {"correspondence", ModelKind::Correspondence}};
const Choices<InfluenceKind> kInfluence{{"constant", InfluenceKind::Constant},
                                        {"inverse", InfluenceKind::Inverse},
                                        {"gaussian", InfluenceKind::Gaussian}};
const Choices<StressMeasure> kStress{{"paper", StressMeasure::Paper},
                                     {"svk", StressMeasure::StVenantKirchhoff}};
const Choices<CorrespondenceFormulation> kFormulations{
    {"point", CorrespondenceFormulation::Point},
    {"bond_level", CorrespondenceFormulation::BondLevel}};
const Choices<BrokenBonds> kBrokenBonds{{"none", BrokenBonds::None},
                                        {"compression", BrokenBonds::Compression}};
const Choices<FailureKind> kFailure{{"none", FailureKind::None},
                                    {"critical_stretch", FailureKind::CriticalStretch},
                                    {"equivalent_strain", FailureKind::EquivalentStrain}};
const Choices<StabilizationKind> kStabilization{{"none", StabilizationKind::None},
                                                {"littlewood", StabilizationKind::Littlewood},
                                                {"silling2017", StabilizationKind::Silling2017},
                                                {"wan2019", StabilizationKind::Wan2019}};
const Choices<Integrator> kIntegrators{{"symplectic_euler", Integrator::SymplecticEuler},
                                       {"velocity_verlet", Integrator::VelocityVerlet}};
const Choices<ShapeKind> kShapes{{"box", ShapeKind::Box}, {"cylinder", ShapeKind::Cylinder}};
const Choices<int> kAxes{{"x", 0}, {"y", 1}, {"z", 2}};
const Choices<BoundaryKind> kBoundaryKinds{{"fixed", BoundaryKind::Fixed},
                                           {"velocity", BoundaryKind::Velocity}};
const Choices<RegionKind> kRegions{
    {"all", RegionKind::All}, {"box", RegionKind::Box}, {"edges", RegionKind::Edges}};
const Choices<int> kSides{{"xmin", XMin}, {"xmax", XMax}, {"ymin", YMin},
                          {"ymax", YMax}, {"zmin", ZMin}, {"zmax", ZMax}};
const Choices<FamilyRule> kFamily{{"inclusive", FamilyRule::Inclusive},
                                  {"exclusive", FamilyRule::Exclusive}};
const Choices<PartitionMethod> kPartition{{"auto", PartitionMethod::Auto},
                                          {"points", PartitionMethod::Points},
                                          {"cells", PartitionMethod::Cells}};
const Choices<RigidRepresentation> kRepresentation{{"points", RigidRepresentation::Points},
                                                   {"analytic", RigidRepresentation::Analytic}};
const std::vector<std::string> kFieldNames{"displacement", "velocity", "damage", "von_mises_stress",
                                           "body"};

const char* kAxisName[3] = {"x", "y", "z"};

template <class E> std::string name_of(const Choices<E>& c, E v) {
  for (const auto& [name, value] : c)
    if (value == v) return name;
  return "?";
}

// Reads a box's min/max and checks max > min componentwise.
void read_box(const Ctx& ctx, const MapView& m, Vec3& lo, Vec3& hi) {
  lo = m.vec3("min", "m");
  hi = m.vec3("max", "m");
  for (int a = 0; a < 3; ++a)
    if (!(hi[a] > lo[a]))
      ctx.fail(m.sub("max"), std::string("expected max > min in every component, but max.") +
                                 kAxisName[a] + " = " + num_text(hi[a]) + " <= min." +
                                 kAxisName[a] + " = " + num_text(lo[a]) + " (m)");
}

// The failure's critical value, given or derived from fracture_energy (exactly one of the two);
// the resolved scene writes the derived one as derived_<key>, which must then agree.
void read_critical_value(const Ctx& ctx, const MapView& f, Material& mat, double horizon) {
  const bool stretch = mat.failure.kind == FailureKind::CriticalStretch;
  const std::string key = stretch ? "critical_stretch" : "critical_equivalent_strain";
  const std::string derived = "derived_" + key;
  double& value = stretch ? mat.failure.critical_stretch : mat.failure.critical_equivalent_strain;
  const std::string why = fracture_energy_unavailable(mat.model, mat.failure.kind);
  if (!f.has("fracture_energy")) {
    f.forbid(derived, "written by icepd in the resolved scene beside fracture_energy, and read "
                      "only with it; give " +
                          key + " or fracture_energy");
    if (!f.has(key))
      f.missing(key, std::string("a positive number") +
                         (why.empty() ? ", or fracture_energy: G_c in J/m^2 instead" : ""));
    value = f.number(key, positive());
    return;
  }
  if (!why.empty()) ctx.fail(f.sub("fracture_energy"), why);
  const std::string relation = fracture_energy_relation(mat);
  if (f.has(key))
    ctx.fail(f.sub("fracture_energy"), "give either " + key + " or fracture_energy, not both (" +
                                           key + " is derived from fracture_energy G by " +
                                           relation + ")");
  mat.failure.fracture_energy = f.number("fracture_energy", positive("J/m^2"));
  value = critical_value_for(mat, mat.failure.fracture_energy, horizon);
  if (f.has(derived)) {
    const double written = f.number(derived, positive());
    if (!(std::abs(written - value) <= 1e-12 * value))
      ctx.fail(f.sub(derived),
               "expected " + num_text(value) +
                   ", the value this icepd derives from fracture_energy " +
                   num_text(mat.failure.fracture_energy) + " J/m^2 by " + relation + ", found " +
                   num_text(written) +
                   " (a resolved scene from an icepd with another relation; remove the key to "
                   "use this one)");
  }
}

// Material, body and boundary names become HDF5 paths (checkpoint datasets, history
// columns), PETSc-style prefixes and --set key paths: letters, digits, '-' and '_', starting
// with a letter or digit, at most kMaxNameLength characters (docs/scene-format.md, "Names").
constexpr std::size_t kMaxNameLength = 64;

void check_name(const Ctx& ctx, const std::string& key_path, const std::string& name,
                const char* what) {
  const bool ok = !name.empty() && name.size() <= kMaxNameLength &&
                  std::isalnum(static_cast<unsigned char>(name.front())) &&
                  std::all_of(name.begin(), name.end(), [](char c) {
                    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_';
                  });
  if (!ok)
    ctx.fail(key_path, std::string("expected a ") + what +
                           " name of at most 64 letters, digits, '-' and '_' that starts with a "
                           "letter or digit, found " +
                           quote(name));
}

Material read_material(const Ctx& ctx, const std::string& name, const YAML::Node& node,
                       const std::string& path, double horizon) {
  check_name(ctx, path, name, "material");
  MapView m(ctx, node, path, "a map describing material '" + name + "'");
  m.allow({"model", "density", "youngs_modulus", "poisson_ratio", "influence", "stress",
           "formulation", "failure", "stabilization"});
  Material mat;
  mat.name = name;
  mat.model = m.choice("model", kModels);
  const bool corr = mat.model == ModelKind::Correspondence;
  const std::string model_name = name_of(kModels, mat.model);
  mat.density = m.number("density", positive("kg/m^3"));
  mat.youngs_modulus = m.number("youngs_modulus", positive("Pa"));
  NumRule nu{"a number with -1 < poisson_ratio < 0.5", [](double v) { return v > -1 && v < 0.5; }};
  if (mat.model == ModelKind::PMB)
    mat.poisson_ratio = m.number_or("poisson_ratio", 0.25, nu);
  else
    mat.poisson_ratio = m.number("poisson_ratio", nu);
  mat.influence = m.choice_or("influence", InfluenceKind::Constant, kInfluence);
  if (!corr)
    m.forbid("stress", "only valid for model correspondence (material '" + name + "' has model " +
                           model_name + ")");
  mat.stress = m.choice_or("stress", StressMeasure::Paper, kStress);
  if (!corr)
    m.forbid("formulation", "only valid for model correspondence (material '" + name +
                                "' has model " + model_name + ")");
  mat.formulation = m.choice_or("formulation", CorrespondenceFormulation::Point, kFormulations);

  if (m.has("failure")) {
    MapView f = m.map("failure", "a map {type: none | critical_stretch | equivalent_strain, ...}");
    f.allow({"type", "critical_stretch", "critical_equivalent_strain", "fracture_energy",
             "derived_critical_stretch", "derived_critical_equivalent_strain", "broken_bonds",
             "restitution"});
    mat.failure.kind = f.choice("type", kFailure);
    if (mat.failure.kind == FailureKind::None)
      f.forbid("broken_bonds", "only valid with failure type critical_stretch or equivalent_strain "
                               "(type is none: no bond breaks)");
    mat.failure.broken_bonds = f.choice_or("broken_bonds", BrokenBonds::None, kBrokenBonds);
    if (mat.failure.broken_bonds != BrokenBonds::Compression)
      f.forbid("restitution", "only valid with broken_bonds: compression (a broken bond that "
                              "does nothing has no collision to damp)");
    mat.failure.restitution = f.number_or(
        "restitution", 1.0,
        NumRule{"a number with 0 < restitution <= 1", [](double v) { return v > 0 && v <= 1; }});
    if (mat.failure.kind == FailureKind::EquivalentStrain && !corr)
      ctx.fail(f.sub("type"), "failure type 'equivalent_strain' is only valid for model "
                              "correspondence (material '" +
                                  name + "' has model " + model_name + "; use critical_stretch)");
    const std::string t = name_of(kFailure, mat.failure.kind);
    for (const char* key : {"critical_stretch", "derived_critical_stretch"})
      if (mat.failure.kind != FailureKind::CriticalStretch)
        f.forbid(key, "only valid with failure type critical_stretch (type is " + t + ")");
    for (const char* key : {"critical_equivalent_strain", "derived_critical_equivalent_strain"})
      if (mat.failure.kind != FailureKind::EquivalentStrain)
        f.forbid(key, "only valid with failure type equivalent_strain (type is " + t + ")");
    if (mat.failure.kind == FailureKind::None)
      f.forbid("fracture_energy",
               "only valid with failure type critical_stretch or equivalent_strain (type is none)");
    else
      read_critical_value(ctx, f, mat, horizon);
  }

  if (m.has("stabilization")) {
    if (!corr)
      ctx.fail(m.sub("stabilization"), "only valid for model correspondence (material '" + name +
                                           "' has model " + model_name + ")");
    MapView s = m.map("stabilization",
                      "a map {type: none | littlewood | silling2017 | wan2019, coefficient: c}");
    s.allow({"type", "coefficient"});
    mat.stabilization.kind = s.choice("type", kStabilization);
    if (mat.formulation == CorrespondenceFormulation::BondLevel &&
        mat.stabilization.kind != StabilizationKind::None)
      ctx.fail(s.sub("type"), "formulation bond_level has no zero-energy modes to stabilise: "
                              "expected stabilization type none (or no stabilization key), "
                              "found " +
                                  name_of(kStabilization, mat.stabilization.kind));
    if (mat.stabilization.kind == StabilizationKind::None)
      s.forbid("coefficient", "not used with stabilization type none");
    else
      mat.stabilization.coefficient = s.number("coefficient", non_negative());
  }
  return mat;
}

Shape read_shape(const Ctx& ctx, const MapView& body) {
  MapView m = body.map("shape", "a map {type: box | cylinder, ...}");
  Shape s;
  s.kind = m.choice("type", kShapes);
  if (s.kind == ShapeKind::Box) {
    m.allow({"type", "min", "max"}, " for a box");
    read_box(ctx, m, s.min, s.max);
  } else {
    m.allow({"type", "base", "axis", "radius", "length"}, " for a cylinder");
    s.base = m.vec3("base", "m");
    s.axis = m.choice("axis", kAxes);
    s.radius = m.number("radius", positive("m"));
    s.length = m.number("length", positive("m"));
  }
  return s;
}

void bounds_of(const Shape& s, Vec3& lo, Vec3& hi) {
  if (s.kind == ShapeKind::Box) {
    lo = s.min;
    hi = s.max;
    return;
  }
  for (int a = 0; a < 3; ++a) {
    if (a == s.axis)
      lo[a] = s.base[a], hi[a] = s.base[a] + s.length;
    else
      lo[a] = s.base[a] - s.radius, hi[a] = s.base[a] + s.radius;
  }
}

Body read_body(const Ctx& ctx, const YAML::Node& node, const std::string& path) {
  MapView m(ctx, node, path, "a map describing a body {name, material | rigid, shape, ...}");
  m.allow({"name", "material", "rigid", "representation", "shape", "initial_velocity", "motion"});
  Body b;
  b.name = m.string("name");
  check_name(ctx, join(path, "name"), b.name, "body");
  b.rigid = m.boolean_or("rigid", false);
  if (b.rigid) {
    m.forbid("material", "rigid bodies have no material (remove it, or set rigid: false)");
    m.forbid("initial_velocity", "only valid for deformable bodies (rigid bodies use motion)");
    b.representation = m.choice_or("representation", RigidRepresentation::Points, kRepresentation);
    if (m.has("motion")) {
      MapView mo = m.map("motion", "a map {velocity: [vx, vy, vz], ramp_time: t}");
      mo.allow({"velocity", "ramp_time"});
      b.motion.velocity = mo.vec3("velocity", "m/s");
      b.motion.ramp_time = mo.number_or("ramp_time", 0.0, non_negative("s"));
    }
  } else {
    m.forbid("representation", "only valid for rigid bodies (rigid: true)");
    m.forbid("motion", "only valid for rigid bodies (rigid: true); deformable bodies use "
                       "initial_velocity or boundaries");
    if (!m.has("material"))
      m.missing("material", "the name of a material (deformable bodies need one; rigid bodies "
                            "set rigid: true)");
    b.material = m.string("material");
    b.initial_velocity = m.vec3_or("initial_velocity", Vec3{}, "m/s");
  }
  b.shape = read_shape(ctx, m);
  return b;
}

Boundary read_boundary(const Ctx& ctx, const YAML::Node& node, const std::string& path,
                       const std::vector<Body>& bodies) {
  MapView m(ctx, node, path, "a map describing a boundary condition {name, body, type, region}");
  m.allow({"name", "body", "type", "velocity", "region"});
  Boundary bc;
  bc.name = m.string("name");
  check_name(ctx, join(path, "name"), bc.name, "boundary");
  bc.body = m.string("body");
  auto it =
      std::find_if(bodies.begin(), bodies.end(), [&](const Body& b) { return b.name == bc.body; });
  if (it == bodies.end()) {
    std::vector<std::string> names;
    for (const auto& b : bodies)
      if (!b.rigid) names.push_back(b.name);
    ctx.fail(m.sub("body"),
             "expected the name of a deformable body (" +
                 (names.empty() ? std::string("there are none") : "one of " + list_words(names)) +
                 "), found " + quote(bc.body) + ", which is not a body");
  }
  if (it->rigid)
    ctx.fail(m.sub("body"), "expected the name of a deformable body, found " + quote(bc.body) +
                                ", which is rigid (rigid bodies move by their motion)");
  bc.kind = m.choice("type", kBoundaryKinds);
  if (bc.kind == BoundaryKind::Velocity)
    bc.velocity = m.vec3("velocity", "m/s");
  else
    m.forbid("velocity", "not allowed for type fixed (use type velocity)");

  MapView r = m.map("region", "a map {type: all | box | edges, ...}");
  bc.region.kind = r.choice("type", kRegions);
  if (bc.region.kind == RegionKind::All) {
    r.allow({"type"}, " for region type all");
  } else if (bc.region.kind == RegionKind::Box) {
    r.allow({"type", "min", "max"}, " for region type box");
    read_box(ctx, r, bc.region.min, bc.region.max);
  } else {
    r.allow({"type", "sides", "layers"}, " for region type edges");
    const std::string sp = r.sub("sides");
    const std::string expect = "a non-empty list of sides from " + list_words(names_of(kSides));
    if (!r.has("sides")) r.missing("sides", expect);
    YAML::Node sides = r.at("sides");
    if (!sides.IsSequence() || sides.size() == 0)
      ctx.fail(sp, "expected " + expect + ", " + found(sides));
    for (std::size_t i = 0; i < sides.size(); ++i) {
      const std::string ep = join(sp, std::to_string(i));
      int side = as_choice(ctx, sides[i], ep, kSides);
      if (std::find(bc.region.sides.begin(), bc.region.sides.end(), side) != bc.region.sides.end())
        ctx.fail(ep, "side " + quote(sides[i].Scalar()) + " is listed twice");
      bc.region.sides.push_back(side);
    }
    if (!r.has("layers")) r.missing("layers", "a whole number >= 1");
    long layers = as_integer(ctx, r.at("layers"), r.sub("layers"), 1);
    if (layers > 1000000)
      ctx.fail(r.sub("layers"), "expected a whole number from 1 to 1000000, found " +
                                    quote(r.at("layers").Scalar()));
    bc.region.layers = static_cast<int>(layers);
  }
  return bc;
}

} // namespace

void validate(const Ctx& ctx, const YAML::Node& root, Scene& sc) {
  MapView top(ctx, root, "", "a map of scene keys (name, lattice, materials, bodies, time, ...)");
  top.allow({"name", "description", "domain", "lattice", "partition", "materials", "bodies",
             "boundaries", "contact", "time", "output", "checkpoint"});
  sc.name = top.string("name");
  // The name becomes the default output directory (out/<name>), so keep it a plain file name.
  const bool plain_name =
      std::isalnum(static_cast<unsigned char>(sc.name.front())) &&
      std::all_of(sc.name.begin(), sc.name.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.';
      });
  if (!plain_name)
    ctx.fail("name", "expected a name made of letters, digits, '-', '_' and '.' that starts with "
                     "a letter or digit (it names the output directory), found " +
                         quote(sc.name));
  sc.description = top.string_or("description", "");

  if (top.has("domain")) {
    MapView d = top.map("domain", "a map {min: [x, y, z], max: [x, y, z]}");
    d.allow({"min", "max"});
    read_box(ctx, d, sc.domain_min, sc.domain_max);
    sc.has_domain = true;
  }

  {
    MapView l = top.map("lattice", "a map {spacing: dx, horizon_factor: m}");
    l.allow({"spacing", "horizon_factor", "family", "jitter", "seed"});
    sc.spacing = l.number("spacing", positive("m"));
    sc.horizon_factor = l.number_or(
        "horizon_factor", 3.0,
        {"a number >= 1 (the horizon, horizon_factor * spacing, must be at least one spacing)",
         [](double v) { return v >= 1; }});
    sc.family = l.choice_or("family", FamilyRule::Inclusive, kFamily);
    // Below 1 a point stays inside its own lattice cell (|offset| <= a dx/2 < dx/2 per axis).
    sc.jitter = l.number_or("jitter", 0.0,
                            {"a number with 0 <= jitter < 1 (a fraction of the spacing: each point "
                             "moves at most jitter * spacing / 2 along each axis)",
                             [](double v) { return v >= 0 && v < 1; }});
    sc.jitter_seed = l.integer_or("seed", kDefaultJitterSeed, 0);
    // The resolved scene stores the seed as a JSON number, compared as a double on restart.
    if (sc.jitter_seed > (1L << 53))
      ctx.fail(l.sub("seed"), "expected a whole number from 0 to 2^53 = 9007199254740992, found " +
                                  quote(l.at("seed").Scalar()));
  }
  sc.partition = top.choice_or("partition", PartitionMethod::Auto, kPartition);

  if (top.has("materials")) {
    MapView mats = top.map("materials", "a map from material name to material");
    for (auto it = root["materials"].begin(); it != root["materials"].end(); ++it) {
      const std::string name = it->first.Scalar();
      sc.materials.push_back(read_material(ctx, name, it->second, mats.sub(name), sc.horizon()));
    }
  }

  if (!top.has("bodies")) top.missing("bodies", "a non-empty list of bodies");
  const YAML::Node bodies = top.at("bodies");
  if (!bodies.IsSequence() || bodies.size() == 0)
    ctx.fail("bodies", "expected a non-empty list of bodies, " + found(bodies));
  bool any_rigid = false;
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const std::string bp = join("bodies", std::to_string(i));
    Body b = read_body(ctx, bodies[i], bp);
    for (std::size_t j = 0; j < sc.bodies.size(); ++j)
      if (sc.bodies[j].name == b.name)
        ctx.fail(join(bp, "name"), "duplicate body name " + quote(b.name) +
                                       " (already used by bodies." + std::to_string(j) + ")");
    if (!b.rigid) {
      auto mit = std::find_if(sc.materials.begin(), sc.materials.end(),
                              [&](const Material& m) { return m.name == b.material; });
      if (mit == sc.materials.end()) {
        std::vector<std::string> names;
        for (const auto& m : sc.materials) names.push_back(m.name);
        ctx.fail(
            join(bp, "material"),
            "expected the name of a material defined under 'materials' (" +
                (names.empty() ? std::string("none are defined") : "one of " + list_words(names)) +
                "), found " + quote(b.material));
      }
    }
    if (sc.has_domain) {
      Vec3 lo{}, hi{};
      bounds_of(b.shape, lo, hi);
      for (int a = 0; a < 3; ++a)
        if (lo[a] < sc.domain_min[a] || hi[a] > sc.domain_max[a])
          ctx.fail(join(bp, "shape"),
                   "body " + quote(b.name) + " extends outside the domain: its " + kAxisName[a] +
                       " range [" + num_text(lo[a]) + ", " + num_text(hi[a]) +
                       "] m is not inside the domain's [" + num_text(sc.domain_min[a]) + ", " +
                       num_text(sc.domain_max[a]) + "] m");
    }
    any_rigid = any_rigid || b.rigid;
    sc.bodies.push_back(std::move(b));
  }

  if (top.has("boundaries")) {
    const YAML::Node bcs = top.at("boundaries");
    if (!bcs.IsSequence())
      ctx.fail("boundaries", "expected a list of boundary conditions, " + found(bcs));
    for (std::size_t i = 0; i < bcs.size(); ++i) {
      const std::string bp = join("boundaries", std::to_string(i));
      Boundary bc = read_boundary(ctx, bcs[i], bp, sc.bodies);
      for (std::size_t j = 0; j < sc.boundaries.size(); ++j)
        if (sc.boundaries[j].name == bc.name)
          ctx.fail(join(bp, "name"), "duplicate boundary name " + quote(bc.name) +
                                         " (already used by boundaries." + std::to_string(j) + ")");
      sc.boundaries.push_back(std::move(bc));
    }
  }

  sc.contact.enabled = any_rigid;
  if (top.has("contact")) {
    MapView c =
        top.map("contact", "a map {enabled, stiffness_factor, radius_factor, damping_ratio}");
    c.allow({"enabled", "stiffness_factor", "radius_factor", "damping_ratio"});
    sc.contact.enabled = c.boolean_or("enabled", any_rigid);
    sc.contact.stiffness_factor = c.number_or("stiffness_factor", 5.0, positive());
    // The contact reach 2 r_sh = 2 radius_factor dx is a penalty layer at the lattice scale
    // (the paper's 0.5 gives one dx); past the horizon ice would feel the structure from
    // farther than it feels other ice, and the pair search and the contact's stable-step count
    // grow as (reach / dx)^3 (1e6 never finished its set-up): at most horizon_factor / 2.
    const double reach_limit = 0.5 * sc.horizon_factor;
    sc.contact.radius_factor = c.number_or(
        "radius_factor", 0.5,
        {"a positive number <= " + num_text(reach_limit) +
             " (half of lattice.horizon_factor = " + num_text(sc.horizon_factor) +
             ": the contact reach 2 * radius_factor * spacing must not exceed the horizon)",
         [reach_limit](double v) { return v > 0 && v <= reach_limit; }});
    sc.contact.damping_ratio = c.number_or("damping_ratio", 0.0, non_negative());
  }

  {
    MapView t = top.map("time", "a map {dt, end_time and/or steps, ...}");
    t.allow({"dt", "safety_factor", "end_time", "steps", "integrator", "allow_unstable_dt"});
    if (t.has("dt")) {
      const YAML::Node dt = t.at("dt");
      if (dt.IsScalar() && dt.Scalar() == "auto") {
        sc.time.dt_auto = true;
      } else {
        sc.time.dt_auto = false;
        sc.time.dt = as_number(ctx, dt, t.sub("dt"),
                               {"'auto' or a positive number (s)", [](double v) { return v > 0; }});
      }
    }
    sc.time.safety_factor = t.number_or(
        "safety_factor", 0.8,
        {"a number with 0 < safety_factor <= 1", [](double v) { return v > 0 && v <= 1; }});
    if (!t.has("end_time") && !t.has("steps"))
      ctx.fail("time", "missing required key: give end_time (s) and/or steps (whole number)");
    sc.time.end_time = t.number_or("end_time", 0.0, positive("s"));
    sc.time.steps = t.integer_or("steps", 0, 1);
    // What can be known before the terms set dt: the step count, and everything for an
    // explicit dt (an auto dt is checked the same way by the plan, src/run/plan.cpp).
    std::string key;
    std::string problem =
        sc.time.steps > kMaxSteps ? time_plan_problem(sc.time, 1.0, key) : std::string();
    if (problem.empty() && !sc.time.dt_auto) problem = time_plan_problem(sc.time, sc.time.dt, key);
    if (!problem.empty()) ctx.fail(key, problem);
    sc.time.integrator = t.choice_or("integrator", Integrator::SymplecticEuler, kIntegrators);
    sc.time.allow_unstable_dt = t.boolean_or("allow_unstable_dt", false);
  }

  if (top.has("output")) {
    MapView o = top.map("output", "a map {history_every, fields_every, fields, progress_seconds}");
    o.allow({"history_every", "fields_every", "fields", "progress_seconds"});
    sc.output.history_every = o.integer_or("history_every", 1, 1);
    sc.output.fields_every = o.integer_or("fields_every", 0, 0);
    sc.output.progress_seconds = o.number_or("progress_seconds", 5.0, positive("s"));
    if (o.has("fields")) {
      const YAML::Node f = o.at("fields");
      const std::string fp = o.sub("fields");
      if (!f.IsSequence())
        ctx.fail(fp, "expected a list of field names from " + list_words(kFieldNames) + ", " +
                         found(f));
      sc.output.fields.clear();
      for (std::size_t i = 0; i < f.size(); ++i) {
        const std::string ep = join(fp, std::to_string(i));
        const YAML::Node e = f[i];
        if (!e.IsScalar() ||
            std::find(kFieldNames.begin(), kFieldNames.end(), e.Scalar()) == kFieldNames.end())
          ctx.fail(ep, "expected one of " + list_words(kFieldNames) + ", " + found(e));
        if (std::find(sc.output.fields.begin(), sc.output.fields.end(), e.Scalar()) !=
            sc.output.fields.end())
          ctx.fail(ep, "field " + quote(e.Scalar()) + " is listed twice");
        sc.output.fields.push_back(e.Scalar());
      }
    }
  }
  if (top.has("checkpoint")) {
    MapView c = top.map("checkpoint", "a map {every_steps, every_minutes, keep}");
    c.allow({"every_steps", "every_minutes", "keep"});
    sc.checkpoint.every_steps = c.integer_or("every_steps", 0, 0);
    sc.checkpoint.every_minutes = c.number_or("every_minutes", 0.0, non_negative("min"));
    sc.checkpoint.keep = c.integer_or("keep", 2, 1);
  }
}

} // namespace scene_detail

using namespace scene_detail;

std::string scene_word(ModelKind v) {
  return name_of(kModels, v);
}
std::string scene_word(FailureKind v) {
  return name_of(kFailure, v);
}
std::string scene_word(InfluenceKind v) {
  return name_of(kInfluence, v);
}
std::string scene_word(StressMeasure v) {
  return name_of(kStress, v);
}
std::string scene_word(StabilizationKind v) {
  return name_of(kStabilization, v);
}
std::string scene_word(Integrator v) {
  return name_of(kIntegrators, v);
}
std::string scene_word(ShapeKind v) {
  return name_of(kShapes, v);
}
std::string scene_word(BoundaryKind v) {
  return name_of(kBoundaryKinds, v);
}
std::string scene_word(RegionKind v) {
  return name_of(kRegions, v);
}
std::string scene_word(PartitionMethod v) {
  return name_of(kPartition, v);
}
std::string scene_word(FamilyRule v) {
  return name_of(kFamily, v);
}
std::string scene_word(BrokenBonds v) {
  return name_of(kBrokenBonds, v);
}
std::string scene_word(CorrespondenceFormulation v) {
  return name_of(kFormulations, v);
}
std::string scene_word(RigidRepresentation v) {
  return name_of(kRepresentation, v);
}
std::string axis_word(int axis) {
  return name_of(kAxes, axis);
}
std::string side_word(int side) {
  return name_of(kSides, side);
}

} // namespace icepd

namespace icepd {

std::string time_plan_problem(const TimeSettings& time, double dt, std::string& key) {
  std::ostringstream msg;
  msg << std::setprecision(17);
  if (!std::isnormal(dt) || dt < 0) {
    key = "time.dt";
    msg << "expected a positive, finite, normal time step, found dt = " << dt << " s";
    return msg.str();
  }
  if (time.steps > kMaxSteps) {
    key = "time.steps";
    msg << "expected at most " << kMaxSteps
        << " steps (the largest step count PETSc's TS holds, PetscInt), found " << time.steps;
    return msg.str();
  }
  if (time.end_time > 0) {
    const double by_time = std::ceil(time.end_time / dt - 1e-9); // exact as a double to 2^53
    key = "time.end_time";
    if (!(by_time <= static_cast<double>(kMaxSteps))) {
      msg << "end_time / dt = " << time.end_time << " s / " << dt << " s = " << by_time
          << " steps, more than the " << kMaxSteps
          << " steps PETSc's TS holds (PetscInt); shorten the run or split it";
      return msg.str();
    }
    if (by_time < 1) {
      msg << "end_time " << time.end_time << " s is shorter than one step (dt = " << dt << " s)";
      return msg.str();
    }
  }
  return "";
}

} // namespace icepd
