#include "core/json.h"

namespace handcast {

StatusOr<nlohmann::json> ParseJson(std::string_view text, const std::string& what) {
  try {
    return nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    // e.what() is "[json.exception.parse_error.101] parse error at line 1, column 5: ...".
    std::string msg = e.what();
    const std::size_t at = msg.find("parse error");
    if (at != std::string::npos) msg = msg.substr(at);
    return ParseError(what + ": not valid JSON: " + msg);
  } catch (const nlohmann::json::exception& e) {
    return ParseError(what + ": not valid JSON: " + e.what());
  }
}

}  // namespace handcast
