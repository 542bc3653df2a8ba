// The cluster's wire pieces that are not the protocol's: subject names (a stream name can never
// add a token or a wildcard), the interest message, the --nats list.
#include "cluster/subjects.h"

#include <gtest/gtest.h>

#include "cluster/nats_bus.h"

namespace handcast::cluster {
namespace {

std::span<const std::uint8_t> Bytes(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

TEST(ClusterSubjects, StreamNamesBecomeOneTokenAndComeBack) {
  for (const std::string& name :
       std::vector<std::string>{"hand", "left hand", "a.b", "*", ">", "%41", "ünïcode", "", "x-y_z",
                                std::string("\0\x7f", 2)}) {
    const std::string token = SubjectToken(name);
    EXPECT_EQ(token.find_first_of(".*> \t"), std::string::npos) << name;
    ASSERT_TRUE(NameFromToken(token)) << token;
    EXPECT_EQ(*NameFromToken(token), name);
  }
  EXPECT_EQ(SubjectToken("hand"), "hand");
  EXPECT_EQ(SubjectToken("a.b"), "a%2Eb");
  EXPECT_FALSE(NameFromToken("%4"));
  EXPECT_FALSE(NameFromToken("%zz"));
  EXPECT_FALSE(NameFromToken("a.b"));
}

TEST(ClusterSubjects, SubjectsNameNodeStreamAndLevel) {
  EXPECT_EQ(FrameSubject("c1", "hand", 2), "handcast.c1.hand.2.frame");
  EXPECT_EQ(KeyframeSubject("c1", "my hand", 0), "handcast.c1.my%20hand.0.keyframe");
  EXPECT_EQ(ControlSubject("c1", "hand"), "handcast.c1.hand.control");
  EXPECT_EQ(InterestSubject("c2"), "handcast.c2.interest");
  EXPECT_EQ(AnnounceSubject("c2"), "handcast.c2.announce");
  EXPECT_EQ(ParseAnnounceSubject(AnnounceSubject("edge-3_b")), "edge-3_b");
  EXPECT_FALSE(ParseAnnounceSubject("handcast.announce"));
  EXPECT_FALSE(ParseAnnounceSubject("handcast.c1.interest"));
  EXPECT_FALSE(ParseAnnounceSubject("handcast.c1.hand.announce"));
  EXPECT_FALSE(ParseAnnounceSubject("handcast.%41.announce"));
  EXPECT_FALSE(ParseAnnounceSubject("other.c1.announce"));
  EXPECT_FALSE(ParseAnnounceSubject("handcast..announce"));
  auto parts = ParseStateSubject(StateSubject("c1", "a.b"));
  ASSERT_TRUE(parts);
  EXPECT_EQ(parts->node, "c1");
  EXPECT_EQ(parts->stream, "a.b");
  EXPECT_FALSE(ParseStateSubject("handcast.c1.hand.frame"));
  EXPECT_FALSE(ParseStateSubject("handcast.c.1.hand.state"));
  EXPECT_FALSE(ParseStateSubject("other.c1.hand.state"));
  EXPECT_TRUE(ValidNodeName("edge-3_b"));
  EXPECT_FALSE(ValidNodeName(""));
  EXPECT_FALSE(ValidNodeName("a.b"));
  EXPECT_FALSE(ValidNodeName(std::string(65, 'a')));
}

// Everything a compute node publishes or is asked on is under handcast.<node>. (the prefix the
// example accounts allow each node's user), whatever the stream's name.
TEST(ClusterSubjects, ANodesSubjectsAreAllUnderItsOwnPrefix) {
  for (const std::string& stream : {std::string("hand"), std::string("c2.hand"), std::string(">")})
    for (const std::string& subject :
         {AnnounceSubject("c1"), FrameSubject("c1", stream, 3), KeyframeSubject("c1", stream, 0),
          ControlSubject("c1", stream), StateSubject("c1", stream), InterestSubject("c1")}) {
      EXPECT_EQ(subject.rfind("handcast.c1.", 0), 0u) << subject;
      EXPECT_EQ(subject.find_first_of("*> "), std::string::npos) << subject;
    }
}

TEST(ClusterSubjects, InterestRoundTripsAndBadOnesAreRefused) {
  Interest in{"e1", {{"hand", 1}, {"a.b", 0}}};
  auto out = ParseInterest(Bytes(EncodeInterest(in)));
  ASSERT_TRUE(out);
  EXPECT_EQ(out->edge, "e1");
  EXPECT_EQ(out->levels, in.levels);
  EXPECT_FALSE(ParseInterest(Bytes("")));
  EXPECT_FALSE(ParseInterest(Bytes("[]")));
  EXPECT_FALSE(ParseInterest(Bytes(R"({"edge": 3, "levels": []})")));
  EXPECT_FALSE(ParseInterest(Bytes(R"({"edge": "e", "levels": {}})")));
  // Entries of the wrong shape are skipped, the rest kept.
  out = ParseInterest(
      Bytes(R"({"edge": "e", "levels": [["hand", -1], ["hand", 300], [1, 2], ["x"], ["ok", 2]]})"));
  ASSERT_TRUE(out);
  ASSERT_EQ(out->levels.size(), 1u);
  EXPECT_EQ(out->levels[0].first, "ok");
}

TEST(ClusterNats, ServerListsAreParsedOrRefusedWithTheReason) {
  auto ok = ParseNatsServers("nats://127.0.0.1:4222, 127.0.0.1:4223,nats://h");
  ASSERT_TRUE(ok.ok()) << ok.status().message();
  EXPECT_EQ(*ok, (std::vector<std::string>{"nats://127.0.0.1:4222", "nats://127.0.0.1:4223",
                                           "nats://h"}));
  for (const char* bad : {"", " , ", "http://x:1", "nats://:4222", "nats://h:0", "nats://h:99999",
                          "nats://h:12ab", "nats://h/x"}) {
    auto r = ParseNatsServers(bad);
    EXPECT_FALSE(r.ok()) << bad;
    if (!r.ok()) {
      EXPECT_NE(r.status().message().find("--nats"), std::string::npos);
    }
  }
}

TEST(NatsServers, CredentialsAndTlsAreKeptAndNeverShown) {
  auto ok = ParseNatsServers("nats://edge:pw1@127.0.0.1:4222,tls://token@h:4443, tls://h");
  ASSERT_TRUE(ok.ok()) << ok.status().message();
  EXPECT_EQ(*ok, (std::vector<std::string>{"nats://edge:pw1@127.0.0.1:4222", "tls://token@h:4443",
                                           "tls://h"}));
  for (const char* bad :
       {"nats://@h:1", "nats://u:secret@h:99999", "nats://u:secret@:4222", "http://u:secret@h:1"}) {
    auto r = ParseNatsServers(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.status().message().find("secret"), std::string::npos) << r.status().message();
  }
  EXPECT_EQ(RedactNatsUrl("nats://edge:pw1@127.0.0.1:4222"), "nats://***@127.0.0.1:4222");
  EXPECT_EQ(RedactNatsUrl("tls://token@h"), "tls://***@h");
  EXPECT_EQ(RedactNatsUrl("nats://127.0.0.1:4222"), "nats://127.0.0.1:4222");
  EXPECT_EQ(RedactNatsUrl("u:p@h:1"), "***@h:1");
}

}  // namespace
}  // namespace handcast::cluster
