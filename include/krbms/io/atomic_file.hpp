// Results files are written atomically: to a temporary file in the same
// folder, flushed, then renamed over the target. A reader never sees a
// half-written file, and an interrupted run leaves the old file (or none).
//
// Output paths are checked (issue 19, docs/safety.md "Output paths"):
//   * an empty path or the filesystem root is refused (UsageError);
//   * an existing target that is not a regular file (a device, FIFO,
//     socket, folder) is refused, never replaced;
//   * a symlink is written through: its target file is replaced, the link
//     stays (a dangling link is refused);
//   * while an InputScope is open (one CLI command), every file the command
//     read is protected: writing over it is refused;
//   * temporaries "<name>.tmp.<pid>" left by a krbms process that no longer
//     runs are removed when the same file is written again.
#pragma once
#include <string>

namespace krbms {

/// Writes `content` to `path` atomically; throws InputError naming the path
/// when the folder is not writable, the target is not a regular file or is an
/// input of the running command, or the write fails.
void write_file_atomic(const std::string& path, const std::string& content);

/// The checks of write_file_atomic without writing: a command calls it
/// before work whose output could not be written (throws as it does).
void check_output_file(const std::string& path);

/// Throws UsageError "<what> '<path>': ..." when `path` is empty or names the
/// filesystem root ("/", "//", "/.", "/.." ...). `what` is the flag
/// ("--out") or keyword that gave it.
void check_output_path(const std::string& path, const std::string& what);

/// Opens an input file for reading: refuses anything but a regular file
/// (without blocking on a FIFO) and files larger than `max_bytes`, then reads
/// it whole. `kind` names the file type in the size message ("TOML file").
/// Throws InputError "<path>: ...". Records the file as an input (InputScope).
std::string read_regular_file(const std::string& path, unsigned long long max_bytes, const std::string& kind);

/// Records `fd` (an open input file) as an input of the running command.
void note_input_fd(int fd);

/// While one is alive, files read through read_regular_file / note_input_fd
/// are protected against write_file_atomic. Nested scopes share one set,
/// cleared when the outermost ends.
class InputScope {
 public:
  InputScope();
  ~InputScope();
  InputScope(const InputScope&) = delete;
  InputScope& operator=(const InputScope&) = delete;
};

}  // namespace krbms
