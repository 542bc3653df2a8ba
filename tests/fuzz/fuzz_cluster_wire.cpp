// The bytes a cluster node takes from NATS that are not protocol messages (those go through
// fuzz_protocol): an edge's interest message, subjects (state subjects, reply subjects' stream
// tokens), and the --nats list. Nothing may crash; what parses must round-trip.
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string>

#include "cluster/nats_bus.h"
#include "cluster/subjects.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace handcast::cluster;
  const std::span<const std::uint8_t> bytes(data, size);
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (auto interest = ParseInterest(bytes)) {
    const std::string again = EncodeInterest(*interest);
    auto reparsed =
        ParseInterest({reinterpret_cast<const std::uint8_t*>(again.data()), again.size()});
    if (!reparsed || reparsed->edge != interest->edge || reparsed->levels != interest->levels)
      std::abort();
  }
  if (auto name = NameFromToken(text))
    if (NameFromToken(SubjectToken(*name)) != name) std::abort();
  if (NameFromToken(SubjectToken(text)) != text) std::abort();
  if (auto parts = ParseStateSubject(text)) {
    auto again = ParseStateSubject(StateSubject(parts->node, parts->stream));
    if (!again || again->node != parts->node || again->stream != parts->stream) std::abort();
  }
  if (auto node = ParseAnnounceSubject(text))
    if (AnnounceSubject(*node) != text || !ValidNodeName(*node)) std::abort();
  (void)handcast::ParseNatsServers(text);
  return 0;
}
