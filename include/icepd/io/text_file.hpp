// Files replaced atomically: small text files (scene.yaml, run.json, guard.json, fields.xdmf)
// and the rename that publishes a finished checkpoint.
#pragma once

#include <string>

namespace icepd {

// Write atomically (temporary name, fsync, rename). Caller decides which rank writes.
void write_text_file_atomic(const std::string& path, const std::string& text);

// The same steps for a file written by other means (a checkpoint): fsync_file flushes it to
// disk, rename_durably renames it and fsyncs the directory so the rename survives a crash.
// Both throw one line naming the file and the failed call.
void fsync_file(const std::string& path);
void rename_durably(const std::string& from, const std::string& to);

} // namespace icepd
