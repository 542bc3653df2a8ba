// JSON text to a document, with the parser's own words on failure ("line 1, column 32: syntax
// error while parsing value ...") so a user can find the fault. Depth- and size-limited input is
// the caller's business (ReadFileToString caps sizes).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "core/status.h"

namespace handcast {

// `what` names the text in messages (a file path, "sample").
StatusOr<nlohmann::json> ParseJson(std::string_view text, const std::string& what);

}  // namespace handcast
