#include "active_mvs/common/atomic_file.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace common {

namespace {

std::string errorText(int err) { return err != 0 ? std::strerror(err) : "unknown error"; }

// Writes `target` through `write`, checking the open, every buffered write, the flush and
// the close.
bool writeStream(const std::string& target,
                 const std::function<bool(std::ostream&, std::string*)>& write, std::string* why) {
  errno = 0;
  std::ofstream out(target, std::ios::binary | std::ios::trunc);
  if (!out) return invalid(why, "cannot open '" + target + "': " + errorText(errno));
  std::string write_why;
  errno = 0;
  const bool written = write(out, &write_why);
  const int write_errno = errno;
  // The stream failed (a full disk): the system's reason, whatever the writer concluded.
  if (!out) return invalid(why, "cannot write '" + target + "': " + errorText(write_errno));
  if (!written) return invalid(why, "writing '" + target + "': " + write_why);
  errno = 0;
  out.flush();
  if (!out) return invalid(why, "cannot write '" + target + "': " + errorText(errno));
  errno = 0;
  out.close();
  if (out.fail()) return invalid(why, "cannot close '" + target + "': " + errorText(errno));
  return true;
}

}  // namespace

bool writeFileAtomically(const std::string& path,
                         const std::function<bool(std::ostream&, std::string*)>& write,
                         std::string* why) {
  if (path.empty()) return invalid(why, "no file name given");
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
    if (S_ISDIR(st.st_mode)) return invalid(why, "'" + path + "' is a directory");
    return writeStream(path, write, why);  // a device or a FIFO: in place
  }
  const std::string tmp = path + ".tmp";
  if (!writeStream(tmp, write, why)) {
    std::remove(tmp.c_str());
    return false;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    return invalid(why, "cannot rename '" + tmp + "' to '" + path + "': " + errorText(err));
  }
  return true;
}

}  // namespace common
}  // namespace active_mvs
