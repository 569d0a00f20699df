// Scene parser: values, defaults, overrides, and one-line errors with file:line and key path.
#include "icepd/scene/scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

using namespace icepd;

namespace {

// Line numbers in the tests below refer to this text (lines are 1-based).
const std::string kBase = R"(name: base
lattice:
  spacing: 0.01
  horizon_factor: 3
materials:
  ice:
    model: pmb
    density: 900
    youngs_modulus: 1.0e8
bodies:
  - name: ice
    material: ice
    shape: {type: box, min: [0, 0, 0], max: [0.1, 0.1, 0.05]}
  - name: pile
    rigid: true
    shape: {type: cylinder, base: [0.2, 0.05, 0], axis: z, radius: 0.02, length: 0.1}
time:
  steps: 10
)";

// kBase with the first occurrence of `from` replaced by `to` (must occur).
std::string with(const std::string& from, const std::string& to, std::string text = kBase) {
  auto pos = text.find(from);
  if (pos == std::string::npos) {
    ADD_FAILURE() << "test bug: '" << from << "' not in the scene text";
    return text;
  }
  text.replace(pos, from.size(), to);
  return text;
}

std::string error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    parse_scene(text, "test.yaml", overrides);
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an InputError: " << e.what();
    return "";
  }
  ADD_FAILURE() << "no error for scene:\n" << text;
  return "";
}

// The error is one line and contains every part.
void expect_error(const std::string& text, const std::vector<std::string>& parts,
                  const std::vector<std::string>& overrides = {}) {
  const std::string msg = error_of(text, overrides);
  EXPECT_EQ(msg.find('\n'), std::string::npos) << "error is not one line: " << msg;
  for (const auto& p : parts)
    EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const std::string kGood = ICEPD_SOURCE_DIR "/tests/scenes/good";
const std::string kBad = ICEPD_SOURCE_DIR "/tests/scenes/bad";

} // namespace

// ----------------------------------------------------------------------------------------------
// Valid scenes

TEST(SceneParse, FullSceneHasEveryValue) {
  const Scene s = load_scene(kGood + "/full.yaml");
  EXPECT_EQ(s.source_path, kGood + "/full.yaml");
  EXPECT_EQ(s.name, "ice-cylinder-full");
  EXPECT_EQ(s.description, "Ice plate pushed against a rigid cylindrical pile");
  ASSERT_TRUE(s.has_domain);
  EXPECT_EQ(s.domain_min, (Vec3{-0.1, -0.1, -0.1}));
  EXPECT_EQ(s.domain_max, (Vec3{1.1, 0.6, 0.2}));
  EXPECT_DOUBLE_EQ(s.spacing, 0.01);
  EXPECT_DOUBLE_EQ(s.horizon_factor, 3.015);
  EXPECT_DOUBLE_EQ(s.horizon(), 0.03015);
  EXPECT_EQ(s.partition, PartitionMethod::Cells);

  ASSERT_EQ(s.materials.size(), 2u);
  const Material& ice = s.materials[0];
  EXPECT_EQ(ice.name, "ice");
  EXPECT_EQ(ice.model, ModelKind::Correspondence);
  EXPECT_DOUBLE_EQ(ice.density, 900);
  EXPECT_DOUBLE_EQ(ice.youngs_modulus, 120e6);
  EXPECT_DOUBLE_EQ(ice.poisson_ratio, 0.3);
  EXPECT_EQ(ice.influence, InfluenceKind::Gaussian);
  EXPECT_EQ(ice.stress, StressMeasure::StVenantKirchhoff);
  EXPECT_EQ(ice.failure.kind, FailureKind::EquivalentStrain);
  EXPECT_DOUBLE_EQ(ice.failure.critical_equivalent_strain, 0.001);
  EXPECT_EQ(ice.stabilization.kind, StabilizationKind::Silling2017);
  EXPECT_DOUBLE_EQ(ice.stabilization.coefficient, 0.1);
  const Material& soft = s.materials[1];
  EXPECT_EQ(soft.name, "soft-ice");
  EXPECT_EQ(soft.model, ModelKind::LPS);
  EXPECT_EQ(soft.influence, InfluenceKind::Inverse);
  EXPECT_EQ(soft.failure.kind, FailureKind::CriticalStretch);
  EXPECT_DOUBLE_EQ(soft.failure.critical_stretch, 0.002);
  EXPECT_DOUBLE_EQ(soft.youngs_modulus, 5.0e7);

  ASSERT_EQ(s.bodies.size(), 3u);
  const Body& plate = s.bodies[0];
  EXPECT_EQ(plate.name, "ice");
  EXPECT_FALSE(plate.rigid);
  EXPECT_EQ(plate.material, "ice");
  EXPECT_EQ(plate.shape.kind, ShapeKind::Box);
  EXPECT_EQ(plate.shape.max, (Vec3{1.0, 0.5, 0.05}));
  EXPECT_EQ(plate.initial_velocity, (Vec3{-0.1, 0, 0}));
  EXPECT_EQ(&s.material_of(plate), &s.materials[0]);
  const Body& floe = s.bodies[1];
  EXPECT_EQ(floe.shape.kind, ShapeKind::Cylinder);
  EXPECT_EQ(floe.shape.axis, 2);
  EXPECT_DOUBLE_EQ(floe.shape.radius, 0.1);
  EXPECT_DOUBLE_EQ(floe.shape.length, 0.04);
  EXPECT_EQ(&s.material_of(floe), &s.materials[1]);
  const Body& pile = s.bodies[2];
  EXPECT_TRUE(pile.rigid);
  EXPECT_TRUE(pile.material.empty());
  EXPECT_EQ(pile.representation, RigidRepresentation::Analytic);
  EXPECT_EQ(pile.shape.base, (Vec3{1.05, 0.25, -0.05}));
  EXPECT_EQ(pile.motion.velocity, (Vec3{-0.5, 0, 0}));
  EXPECT_DOUBLE_EQ(pile.motion.ramp_time, 0.01);

  ASSERT_EQ(s.boundaries.size(), 3u);
  EXPECT_EQ(s.boundaries[0].name, "fixed-edges");
  EXPECT_EQ(s.boundaries[0].body, "ice");
  EXPECT_EQ(s.boundaries[0].kind, BoundaryKind::Fixed);
  EXPECT_EQ(s.boundaries[0].region.kind, RegionKind::Edges);
  EXPECT_EQ(s.boundaries[0].region.sides, (std::vector<int>{XMin, YMin, YMax}));
  EXPECT_EQ(s.boundaries[0].region.layers, 3);
  EXPECT_EQ(s.boundaries[1].kind, BoundaryKind::Velocity);
  EXPECT_EQ(s.boundaries[1].velocity, (Vec3{0.2, 0, 0}));
  EXPECT_EQ(s.boundaries[1].region.kind, RegionKind::Box);
  EXPECT_EQ(s.boundaries[1].region.min, (Vec3{0.4, 0.15, 0.06}));
  EXPECT_EQ(s.boundaries[2].region.kind, RegionKind::All);

  EXPECT_TRUE(s.contact.enabled);
  EXPECT_DOUBLE_EQ(s.contact.stiffness_factor, 4);
  EXPECT_DOUBLE_EQ(s.contact.radius_factor, 0.6);
  EXPECT_FALSE(s.time.dt_auto);
  EXPECT_DOUBLE_EQ(s.time.dt, 1.0e-7);
  EXPECT_DOUBLE_EQ(s.time.safety_factor, 0.5);
  EXPECT_DOUBLE_EQ(s.time.end_time, 0.02);
  EXPECT_EQ(s.time.steps, 5000);
  EXPECT_EQ(s.time.integrator, Integrator::VelocityVerlet);
  EXPECT_TRUE(s.time.allow_unstable_dt);
  EXPECT_EQ(s.output.history_every, 10);
  EXPECT_EQ(s.output.fields_every, 100);
  EXPECT_EQ(s.output.fields, (std::vector<std::string>{"displacement", "velocity", "damage",
                                                       "von_mises_stress", "body"}));
  EXPECT_DOUBLE_EQ(s.output.progress_seconds, 2.5);

  // key_lines: 1-based line of the key in the file.
  EXPECT_EQ(s.key_lines.at("name"), 2);
  EXPECT_EQ(s.key_lines.at("materials.ice.density"), 10);
  EXPECT_EQ(s.key_lines.at("bodies.2"), 32);
  EXPECT_EQ(s.key_lines.at("bodies.2.shape.radius"), 35);
}

TEST(SceneParse, PmbBlockUsesDefaults) {
  const Scene s = load_scene(kGood + "/pmb-block.yaml");
  EXPECT_EQ(s.name, "pmb-block");
  EXPECT_TRUE(s.description.empty());
  EXPECT_FALSE(s.has_domain);
  EXPECT_DOUBLE_EQ(s.spacing, 0.01);
  EXPECT_DOUBLE_EQ(s.horizon_factor, 3.0);
  EXPECT_EQ(s.partition, PartitionMethod::Auto);
  ASSERT_EQ(s.materials.size(), 1u);
  const Material& m = s.materials[0];
  EXPECT_EQ(m.model, ModelKind::PMB);
  EXPECT_DOUBLE_EQ(m.poisson_ratio, 0.25);
  EXPECT_DOUBLE_EQ(m.bulk_modulus(), 120e6 / 1.5);
  EXPECT_EQ(m.influence, InfluenceKind::Constant);
  EXPECT_EQ(m.stress, StressMeasure::Paper);
  EXPECT_EQ(m.failure.kind, FailureKind::None);
  EXPECT_EQ(m.stabilization.kind, StabilizationKind::None);
  ASSERT_EQ(s.bodies.size(), 1u);
  EXPECT_EQ(s.bodies[0].initial_velocity, (Vec3{0, 0, 0}));
  EXPECT_EQ(s.bodies[0].shape.max, (Vec3{0.05, 0.05, 0.05}));
  ASSERT_EQ(s.boundaries.size(), 1u);
  EXPECT_EQ(s.boundaries[0].region.sides, (std::vector<int>{ZMin}));
  EXPECT_EQ(s.boundaries[0].region.layers, 1);
  EXPECT_FALSE(s.contact.enabled); // no rigid body
  EXPECT_DOUBLE_EQ(s.contact.stiffness_factor, 5);
  EXPECT_DOUBLE_EQ(s.contact.radius_factor, 0.5);
  EXPECT_TRUE(s.time.dt_auto);
  EXPECT_DOUBLE_EQ(s.time.safety_factor, 0.8);
  EXPECT_EQ(s.time.steps, 10);
  EXPECT_DOUBLE_EQ(s.time.end_time, 0.0);
  EXPECT_EQ(s.time.integrator, Integrator::SymplecticEuler);
  EXPECT_FALSE(s.time.allow_unstable_dt);
  EXPECT_EQ(s.output.history_every, 1);
  EXPECT_EQ(s.output.fields_every, 0);
  EXPECT_EQ(s.output.fields, (std::vector<std::string>{"displacement", "velocity", "damage"}));
  EXPECT_DOUBLE_EQ(s.output.progress_seconds, 5.0);
}

TEST(SceneParse, BaseSceneDefaultsAndRigidBody) {
  const Scene s = parse_scene(kBase, "base.yaml");
  EXPECT_TRUE(s.contact.enabled); // default: the scene has a rigid body
  EXPECT_EQ(s.bodies[1].representation, RigidRepresentation::Points);
  EXPECT_EQ(s.bodies[1].motion.velocity, (Vec3{0, 0, 0}));
  EXPECT_DOUBLE_EQ(s.bodies[1].motion.ramp_time, 0.0);
  EXPECT_THROW(s.material_of(s.bodies[1]), InputError);
  // Contact can be switched off explicitly.
  const Scene off = parse_scene(kBase + "contact: {enabled: false}\n", "base.yaml");
  EXPECT_FALSE(off.contact.enabled);
}

TEST(SceneParse, EndTimeAndStepsAreBothKept) {
  const Scene s = parse_scene(with("  steps: 10\n", "  steps: 10\n  end_time: 0.5\n"), "t.yaml");
  EXPECT_EQ(s.time.steps, 10);
  EXPECT_DOUBLE_EQ(s.time.end_time, 0.5);
  const Scene e = parse_scene(with("  steps: 10\n", "  end_time: 1e-3\n"), "t.yaml");
  EXPECT_EQ(e.time.steps, 0);
  EXPECT_DOUBLE_EQ(e.time.end_time, 1e-3);
}

TEST(SceneParse, YamlTextRoundTrips) {
  const Scene a =
      load_scene(kGood + "/full.yaml", {"time.dt=auto", "bodies.2.motion.velocity=[-1, 0, 0]"});
  const Scene b = parse_scene(a.yaml_text, "effective.yaml");
  EXPECT_EQ(b.name, a.name);
  EXPECT_TRUE(b.time.dt_auto);
  EXPECT_EQ(b.bodies[2].motion.velocity, (Vec3{-1, 0, 0}));
  EXPECT_DOUBLE_EQ(b.materials[0].youngs_modulus, a.materials[0].youngs_modulus);
  EXPECT_EQ(b.boundaries.size(), a.boundaries.size());
  EXPECT_EQ(b.output.fields, a.output.fields);
  EXPECT_NE(a.yaml_text.find("velocity_verlet"), std::string::npos);
}

TEST(SceneParse, FailUsesKeyLines) {
  const Scene s = parse_scene(kBase, "base.yaml");
  try {
    s.fail("bodies.0.shape", "too small for the lattice");
    FAIL() << "Scene::fail returned";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "base.yaml:13: key 'bodies.0.shape': too small for the lattice");
  }
  // A key that is not in the file is reported at its nearest parent.
  try {
    s.fail("bodies.1.motion", "missing");
    FAIL() << "Scene::fail returned";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "base.yaml:14: key 'bodies.1.motion': missing");
  }
}

TEST(SceneParse, InputErrorFormat) {
  EXPECT_STREQ(InputError("a.yaml", 3, "x.y", "bad").what(), "a.yaml:3: key 'x.y': bad");
  EXPECT_STREQ(InputError("a.yaml", 0, "x.y", "bad").what(), "a.yaml: key 'x.y': bad");
  EXPECT_STREQ(InputError("a.yaml", 0, "", "bad").what(), "a.yaml: bad");
  EXPECT_STREQ(InputError("a.yaml", 2, "k", "two\nlines").what(), "a.yaml:2: key 'k': two\\nlines");
}

// ----------------------------------------------------------------------------------------------
// Overrides

TEST(SceneOverrides, Scalar) {
  const Scene s = parse_scene(kBase, "base.yaml", {"lattice.spacing=0.005", "name = renamed"});
  EXPECT_DOUBLE_EQ(s.spacing, 0.005);
  EXPECT_EQ(s.name, "renamed");
  EXPECT_EQ(s.key_lines.at("lattice.spacing"), 3); // keeps the original key's line
  EXPECT_NE(s.yaml_text.find("0.005"), std::string::npos);
}

TEST(SceneOverrides, VectorAndListIndex) {
  const Scene s =
      parse_scene(kBase, "base.yaml",
                  {"bodies.1.motion={velocity: [0.5, 0, 0]}", "bodies.1.motion.velocity=[0.25,0,0]",
                   "bodies.0.shape.max.2=0.08", "time.dt=1e-6"});
  EXPECT_EQ(s.bodies[1].motion.velocity, (Vec3{0.25, 0, 0}));
  EXPECT_DOUBLE_EQ(s.bodies[0].shape.max[2], 0.08);
  EXPECT_FALSE(s.time.dt_auto);
  EXPECT_DOUBLE_EQ(s.time.dt, 1e-6);
  EXPECT_EQ(s.key_lines.at("bodies.1.motion"), 0); // new key: no source line
  EXPECT_EQ(s.key_lines.at("time.dt"), 0);
  EXPECT_EQ(s.key_lines.at("bodies.0.shape.max.2"), 13);
}

TEST(SceneOverrides, AutoAndNewSection) {
  const Scene s =
      parse_scene(kBase, "base.yaml",
                  {"time.dt=1e-6", "time.dt=auto", "output={fields: [damage], fields_every: 5}"});
  EXPECT_TRUE(s.time.dt_auto);
  EXPECT_EQ(s.output.fields, (std::vector<std::string>{"damage"}));
  EXPECT_EQ(s.output.fields_every, 5);
}

TEST(SceneOverrides, ValueIsValidatedLikeTheFile) {
  // The override replaces the value of an existing key: the error has that key's line.
  expect_error(kBase,
               {"test.yaml:16: key 'bodies.1.shape.radius'", "expected a positive number (m)",
                "found '-0.02'"},
               {"bodies.1.shape.radius=-0.02"});
  expect_error(kBase, {"test.yaml: key 'time.dt'", "found '.nan'"}, {"time.dt=.nan"});
}

TEST(SceneOverrides, NewKeyIsAnUnknownKeyError) {
  expect_error(kBase,
               {"test.yaml", "key 'lattice.spaceing'", "unknown key",
                "allowed keys: spacing, horizon_factor", "did you mean 'spacing'"},
               {"lattice.spaceing=0.02"});
  expect_error(kBase, {"key 'bodies.0.colour'", "unknown key"}, {"bodies.0.colour=red"});
}

TEST(SceneOverrides, BadPaths) {
  expect_error(kBase, {"test.yaml: --set 'bodies.7.name=x': no list element 7 in 'bodies'"},
               {"bodies.7.name=x"});
  expect_error(kBase, {"--set 'contact.enabled=false'", "no key 'contact' in the scene"},
               {"contact.enabled=false"});
  expect_error(kBase, {"--set 'name.first=x'", "'name' is a single value"}, {"name.first=x"});
  expect_error(kBase, {"--set 'bodies.one.name=x'", "expected an element index, found 'one'"},
               {"bodies.one.name=x"});
  expect_error(kBase, {"--set 'lattice..spacing=1'", "empty component"}, {"lattice..spacing=1"});
  expect_error(kBase, {"--set 'lattice.spacing'", "expected key.path=value"}, {"lattice.spacing"});
  expect_error(kBase, {"--set 'name=[1, 2'", "not valid YAML"}, {"name=[1, 2"});
}

// ----------------------------------------------------------------------------------------------
// Errors: each names the file, the line, the key path and what was expected.

TEST(SceneErrors, SyntaxError) {
  expect_error("name: x\nlattice: {spacing: [0.01, 2}\n", {"test.yaml:2:", "YAML syntax error"});
  expect_error("name: x\nlattice:\n  spacing: 1\n   bad: 2\n",
               {"test.yaml:4:", "YAML syntax error"});
}

TEST(SceneErrors, EmptyScene) {
  expect_error("", {"test.yaml", "the scene is empty"});
  expect_error("# only a comment\n", {"test.yaml", "the scene is empty"});
  expect_error("---\n", {"test.yaml", "the scene is empty"});
}

TEST(SceneErrors, NotAMapAtTopLevel) {
  expect_error("- a\n- b\n", {"test.yaml:1:", "expected a map of scene keys", "found a list of 2"});
  expect_error("hello\n", {"test.yaml:1:", "expected a map of scene keys", "found 'hello'"});
}

TEST(SceneErrors, MissingRequiredKey) {
  expect_error(with("name: base\n", ""),
               {"test.yaml:1: key 'name': missing required key", "expected a string"});
  expect_error(with("  spacing: 0.01\n", ""),
               {"test.yaml:2: key 'lattice.spacing': missing required key",
                "expected a positive number (m)"});
  expect_error(with("    density: 900\n", ""),
               {"test.yaml:6: key 'materials.ice.density': missing required key"});
  expect_error(with("  steps: 10\n", "  integrator: symplectic_euler\n"),
               {"test.yaml:17: key 'time'", "end_time", "steps"});
  expect_error(with("    material: ice\n", ""),
               {"test.yaml:11: key 'bodies.0.material': missing required key"});
}

TEST(SceneErrors, WrongType) {
  expect_error(
      with("spacing: 0.01", "spacing: small"),
      {"test.yaml:3: key 'lattice.spacing': expected a positive number (m), found 'small'"});
  expect_error(with("density: 900", "density: \"900\""),
               {"test.yaml:8: key 'materials.ice.density'", "found the quoted string '900'"});
  expect_error(with("rigid: true", "rigid: yes"),
               {"test.yaml:15: key 'bodies.1.rigid': expected true or false, found 'yes'"});
  expect_error(with("  steps: 10", "  steps: 2.5"),
               {"test.yaml:18: key 'time.steps': expected a whole number >= 1, found '2.5'"});
  expect_error(with("name: base", "name: ../x"),
               {"test.yaml:1: key 'name': expected a name made of letters", "found '../x'"});
  expect_error(with("name: base", "name: {a: 1}"),
               {"test.yaml:1: key 'name': expected a string, found a map"});
  expect_error(with("lattice:\n  spacing: 0.01\n  horizon_factor: 3\n", "lattice: 0.01\n"),
               {"test.yaml:2: key 'lattice': expected a map", "found '0.01'"});
}

TEST(SceneErrors, UnknownKeysAtEveryLevel) {
  expect_error(kBase + "colour: red\n",
               {"test.yaml:19: key 'colour': unknown key", "allowed keys: name,"});
  expect_error(
      with("  horizon_factor: 3", "  horizon: 3"),
      {"test.yaml:4: key 'lattice.horizon': unknown key", "allowed keys: spacing, horizon_factor"});
  expect_error(with("    density: 900", "    densty: 900"),
               {"test.yaml:8: key 'materials.ice.densty'", "did you mean 'density'"});
  expect_error(with("{type: box,", "{type: box, radius: 1,"),
               {"test.yaml:13: key 'bodies.0.shape.radius': unknown key for a box",
                "allowed keys: type, min, max"});
  expect_error(with("  steps: 10", "  steps: 10\n  stpes: 3"), {"test.yaml:19: key 'time.stpes'"});
}

TEST(SceneErrors, BadEnum) {
  expect_error(with("model: pmb", "model: bond"),
               {"test.yaml:7: key 'materials.ice.model': expected one of pmb, lps, correspondence, "
                "found 'bond'"});
  expect_error(with("axis: z", "axis: w"),
               {"test.yaml:16: key 'bodies.1.shape.axis': expected one of x, y, z, found 'w'"});
  expect_error(
      kBase + "partition: graph\n",
      {"test.yaml:19: key 'partition': expected one of auto, points, cells, found 'graph'"});
}

TEST(SceneErrors, NonFiniteNumbers) {
  for (const std::string bad : {".nan", ".inf", "-.inf", ".NaN", "nan", "inf", "1e999"}) {
    expect_error(with("density: 900", "density: " + bad),
                 {"test.yaml:8: key 'materials.ice.density'", "expected a positive number (kg/m^3)",
                  "found '" + bad + "'", "not a finite number"});
  }
  expect_error(with("min: [0, 0, 0]", "min: [0, .nan, 0]"),
               {"test.yaml:13: key 'bodies.0.shape.min.1'", "not a finite number"});
}

TEST(SceneErrors, NegativeOrZeroSizes) {
  expect_error(
      with("radius: 0.02", "radius: -0.02"),
      {"test.yaml:16: key 'bodies.1.shape.radius': expected a positive number (m), found '-0.02'"});
  expect_error(with("spacing: 0.01", "spacing: 0"),
               {"test.yaml:3: key 'lattice.spacing': expected a positive number (m), found '0'"});
  expect_error(with("max: [0.1, 0.1, 0.05]", "max: [0.1, 0, 0.05]"),
               {"test.yaml:13: key 'bodies.0.shape.max'", "expected max > min", "max.y"});
  expect_error(with("length: 0.1", "length: 0"), {"test.yaml:16: key 'bodies.1.shape.length'"});
}

TEST(SceneErrors, HorizonSmallerThanSpacing) {
  expect_error(
      with("horizon_factor: 3", "horizon_factor: 0.5"),
      {"test.yaml:4: key 'lattice.horizon_factor': expected a number >= 1", "found '0.5'"});
}

TEST(SceneErrors, BodyOutsideDomain) {
  expect_error("domain: {min: [0, 0, 0], max: [0.15, 1, 1]}\n" + kBase,
               {"test.yaml:17: key 'bodies.1.shape'", "body 'pile' extends outside the domain",
                "x range [0.18, 0.22]"});
}

TEST(SceneErrors, DuplicateNames) {
  expect_error(with("  - name: pile", "  - name: ice"),
               {"test.yaml:14: key 'bodies.1.name': duplicate body name 'ice'"});
  expect_error(with("    density: 900\n", "    density: 900\n    density: 910\n"),
               {"test.yaml:9: key 'materials.ice.density': duplicate key (first given on line 8)"});
  const std::string bcs =
      "boundaries:\n  - {name: a, body: ice, type: fixed, region: {type: all}}\n"
      "  - {name: a, body: ice, type: fixed, region: {type: all}}\n";
  expect_error(kBase + bcs, {"test.yaml:21: key 'boundaries.1.name': duplicate boundary name 'a'"});
}

TEST(SceneErrors, BoundaryBodyReferences) {
  expect_error(
      kBase + "boundaries:\n  - {name: a, body: plate, type: fixed, region: {type: all}}\n",
      {"test.yaml:20: key 'boundaries.0.body'", "deformable body (one of ice)", "found 'plate'"});
  expect_error(kBase + "boundaries:\n  - {name: a, body: pile, type: fixed, region: {type: all}}\n",
               {"test.yaml:20: key 'boundaries.0.body'", "which is rigid"});
  expect_error(kBase +
                   "boundaries:\n  - {name: a, body: ice, type: velocity, region: {type: all}}\n",
               {"test.yaml:20: key 'boundaries.0.velocity': missing required key"});
  expect_error(kBase + "boundaries:\n  - {name: a, body: ice, type: fixed, velocity: [1, 0, 0], "
                       "region: {type: all}}\n",
               {"test.yaml:20: key 'boundaries.0.velocity': not allowed for type fixed"});
}

TEST(SceneErrors, MaterialNotDefined) {
  expect_error(with("    material: ice", "    material: steel"),
               {"test.yaml:12: key 'bodies.0.material'", "one of ice", "found 'steel'"});
  expect_error(
      with("materials:\n  ice:\n    model: pmb\n    density: 900\n    youngs_modulus: 1.0e8\n", ""),
      {"key 'bodies.0.material'", "none are defined"});
}

TEST(SceneErrors, ModelSpecificKeys) {
  expect_error(with("    youngs_modulus: 1.0e8", "    youngs_modulus: 1.0e8\n    stress: svk"),
               {"test.yaml:10: key 'materials.ice.stress': only valid for model correspondence"});
  expect_error(
      with("    youngs_modulus: 1.0e8", "    youngs_modulus: 1.0e8\n    failure: {type: "
                                        "equivalent_strain, critical_equivalent_strain: 0.01}"),
      {"test.yaml:10: key 'materials.ice.failure.type'", "only valid for model correspondence"});
  expect_error(
      with("    youngs_modulus: 1.0e8",
           "    youngs_modulus: 1.0e8\n    failure: {type: critical_stretch}"),
      {"test.yaml:10: key 'materials.ice.failure.critical_stretch': missing required key"});
  expect_error(with("model: pmb", "model: lps"),
               {"test.yaml:6: key 'materials.ice.poisson_ratio': missing required key"});
  expect_error(
      with("    youngs_modulus: 1.0e8", "    youngs_modulus: 1.0e8\n    poisson_ratio: 0.5"),
      {"test.yaml:10: key 'materials.ice.poisson_ratio'", "-1 < poisson_ratio < 0.5",
       "found '0.5'"});
}

TEST(SceneErrors, RigidAndDeformableKeys) {
  expect_error(with("    rigid: true", "    rigid: true\n    material: ice"),
               {"test.yaml:16: key 'bodies.1.material': rigid bodies have no material"});
  expect_error(with("    material: ice", "    material: ice\n    motion: {velocity: [1, 0, 0]}"),
               {"test.yaml:13: key 'bodies.0.motion': only valid for rigid bodies"});
}

TEST(SceneErrors, VectorLength) {
  expect_error(with("min: [0, 0, 0]", "min: [0, 0]"),
               {"test.yaml:13: key 'bodies.0.shape.min': expected a list of 3 numbers [x, y, z] "
                "(m), found a list of 2 elements"});
  expect_error(with("base: [0.2, 0.05, 0]", "base: 0.2"),
               {"test.yaml:16: key 'bodies.1.shape.base'", "found '0.2'"});
}

TEST(SceneErrors, FileProblemsNameThePath) {
  const std::string missing = "/nonexistent/dir/scene.yaml";
  try {
    load_scene(missing);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos) << e.what();
  }
  try {
    load_scene(kGood);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(kGood), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("directory"), std::string::npos) << e.what();
  }
  // A truly empty (zero-byte) file.
  const auto tmp = std::filesystem::temp_directory_path() / "icepd-test-empty-scene.yaml";
  { std::ofstream(tmp.string()).flush(); }
  try {
    load_scene(tmp.string());
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(tmp.string() + ": the scene is empty"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(tmp);
}

// ----------------------------------------------------------------------------------------------
// Robustness: arbitrary input gives an InputError or a Scene, never another exception or a crash.

TEST(SceneRobustness, HostileYaml) {
  expect_error("a: &x [*x]\n", {"test.yaml"});       // cyclic alias
  expect_error("name: &x {a: *x}\n", {"test.yaml"}); // cyclic alias in a map
  expect_error(std::string(3000, '[') + std::string(3000, ']'), {"test.yaml"});
  // Alias bomb: 10^6 leaves from a few lines.
  std::string bomb = "a: &a [1,1,1,1,1,1,1,1,1,1]\n";
  for (char c = 'b'; c <= 'g'; ++c) {
    std::string prev(1, static_cast<char>(c - 1));
    std::string line = std::string(1, c) + ": &" + std::string(1, c) + " [";
    for (int i = 0; i < 10; ++i) line += (i ? ", *" : "*") + prev;
    bomb += line + "]\n";
  }
  expect_error(bomb, {"test.yaml"});
  expect_error("? [1, 2]\n: 3\n", {"test.yaml:1:", "map keys must be plain names"});
  expect_error("a.b: 1\n", {"test.yaml:1:", "without '.'"});
  expect_error("name: x\n---\nname: y\n", {"test.yaml:2:", "more than one YAML document"});
  // yaml-cpp 0.7's LoadAll never returns on these (a stray ',' at block level).
  expect_error(",\n", {"test.yaml:1: YAML syntax error: unexpected ','"});
  expect_error("name: x\n---\n,\n", {"test.yaml:3: YAML syntax error: unexpected ','"});
  expect_error(",# c\nname: x\n", {"test.yaml:1: YAML syntax error"});
  expect_error("- a\n,\n", {"test.yaml:2: YAML syntax error: unexpected ','"});
  expect_error("~\n", {"test.yaml:1:", "expected a map of scene keys", "found no value"});
  expect_error(std::string("name: \x01\xff\n", 10), {"test.yaml"});
}

TEST(SceneRobustness, EveryPrefixAndLineDeletionOfFullScene) {
  const std::string text = read_file(kGood + "/full.yaml");
  ASSERT_GT(text.size(), 1000u);
  int errors = 0;
  auto check = [&](const std::string& t) {
    try {
      parse_scene(t, "mut.yaml");
    } catch (const InputError& e) {
      ++errors;
      const std::string msg = e.what();
      ASSERT_EQ(msg.rfind("mut.yaml", 0), 0u) << msg;
      ASSERT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
  };
  for (std::size_t n = 0; n < text.size(); n += 3) check(text.substr(0, n));
  std::vector<std::string> lines;
  std::stringstream ss(text);
  for (std::string l; std::getline(ss, l);) lines.push_back(l);
  for (std::size_t skip = 0; skip < lines.size(); ++skip) {
    std::string t;
    for (std::size_t i = 0; i < lines.size(); ++i)
      if (i != skip) t += lines[i] + "\n";
    check(t);
  }
  EXPECT_GT(errors, 100); // most truncations are invalid
}

// ----------------------------------------------------------------------------------------------
// Corpus of malformed scenes: each file's first line is "# expect: <substring of the error>".

TEST(SceneCorpus, EveryBadSceneFailsWithItsMessage) {
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(kBad))
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 60u);
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    std::ifstream in(f);
    std::string first;
    std::getline(in, first);
    const std::string tag = "# expect: ";
    ASSERT_EQ(first.rfind(tag, 0), 0u) << "first line must be '# expect: ...'";
    const std::string expect = first.substr(tag.size());
    ASSERT_FALSE(expect.empty());
    try {
      load_scene(f.string());
      ADD_FAILURE() << "parsed without error";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
      EXPECT_EQ(msg.rfind(f.string(), 0), 0u) << "does not start with the path: " << msg;
      EXPECT_NE(msg.find(expect), std::string::npos) << "expected '" << expect << "' in: " << msg;
    }
  }
}

TEST(SceneCorpus, GoodScenesParse) {
  for (const auto& e : std::filesystem::directory_iterator(kGood)) {
    SCOPED_TRACE(e.path().string());
    EXPECT_NO_THROW(load_scene(e.path().string()));
  }
}
