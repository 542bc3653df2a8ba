// Whole-file reads and atomic writes with errors that name the path.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace handcast {

// Reads at most `max_bytes` (a file larger than that is refused, naming its size).
StatusOr<std::string> ReadFileToString(const std::string& path,
                                       std::uint64_t max_bytes = 512ull << 20);
// Writes to `path.tmp` then renames, so a reader never sees half a file.
Status WriteFileAtomically(const std::string& path, std::string_view bytes);

}  // namespace handcast
