/// \file
/// Writing a result file so that a reader never sees half of it and a failed write is never
/// reported as a success (a full disk, a read-only folder, a device that refuses data).
#pragma once

#include <functional>
#include <iosfwd>
#include <string>

namespace active_mvs {
namespace common {

/// Writes a file through `write`, which fills a binary stream: into `path`.tmp, flushed,
/// closed and then renamed over `path`, so that a reader sees the old file or the whole new
/// one, and a failed write leaves the old one. A `path` that exists and is not a regular file
/// (a device such as /dev/full, a FIFO) is written in place, since renaming over it would
/// replace the device. Every step is checked: false with the cause in *why (the file, the step
/// and the system's error text, e.g. "No space left on device"); a failed temporary file is
/// removed. `write` may itself fail: it returns false and says why.
bool writeFileAtomically(const std::string& path,
                         const std::function<bool(std::ostream&, std::string*)>& write,
                         std::string* why);

}  // namespace common
}  // namespace active_mvs
