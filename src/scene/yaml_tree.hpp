// Private header of the scene layer (src/scene/): the text helpers, the error context and steps
// 2-3 of the parse pipeline (scene.cpp's header comment): the YAML graph copied into a plain
// tree with the line of every key path, then the --set overrides applied to that tree.
#pragma once

#include "icepd/scene/scene.hpp"

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace icepd::scene_detail {

// Replace anything that would break the one-line contract of InputError::what().
std::string one_line(const std::string& s);

std::string join(const std::string& path, const std::string& key);
int line_of_mark(const YAML::Mark& m);
std::string num_text(double v);
std::string quote(const std::string& s);
bool is_quoted(const YAML::Node& n);
std::string found(const YAML::Node& n);
std::string list_words(const std::vector<std::string>& words);
std::size_t edit_distance(std::string_view a, std::string_view b);
std::string trim(std::string_view s);

// ---------------------------------------------------------------------------------------------
// Error context: file name and the line of every key path.

struct Ctx {
  std::string file;
  std::map<std::string, int> lines;
  int root_line = 0;

  // Line of path; a key that is not in the tree (a missing key) is reported at its parent.
  int line_of(std::string path) const {
    for (;;) {
      auto it = lines.find(path);
      if (it != lines.end()) return it->second;
      auto dot = path.rfind('.');
      if (dot == std::string::npos) return root_line;
      path.resize(dot);
    }
  }
  [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
    throw InputError(file, line_of(path), path, msg);
  }
};

// ---------------------------------------------------------------------------------------------
// Step 2: copy the parsed graph into a plain tree, recording key lines.

class Copier {
public:
  Copier(const std::string& file, std::map<std::string, int>* lines) : file_(file), lines_(lines) {}

  YAML::Node copy(const YAML::Node& src, const std::string& path, int depth);

private:
  const std::string& file_;
  std::map<std::string, int>* lines_;
  std::size_t count_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Step 3: overrides.

// Applies one override; returns its key path.
std::string apply_override(YAML::Node& root, const std::string& ov, const std::string& file);

void collect_paths(const YAML::Node& n, const std::string& path, std::vector<std::string>& out);

} // namespace icepd::scene_detail
