#include "net/outbound_queue.h"

#include <gtest/gtest.h>

namespace handcast {
namespace {

SharedBytes Bytes(std::size_t n, std::uint8_t fill) {
  return std::make_shared<const std::vector<std::uint8_t>>(n, fill);
}

// A chained update's alternative (OutboundFrame::fallback): counts how often it is made.
class CountingFallback final : public DeferredBytes {
 public:
  explicit CountingFallback(std::uint8_t fill) : bytes_(Bytes(5, fill)) {}
  SharedBytes Get() const override {
    ++calls;
    return bytes_;
  }
  mutable int calls = 0;

 private:
  SharedBytes bytes_;
};

OutboundFrame Chained(std::uint64_t sequence, std::uint64_t reference,
                      std::shared_ptr<const CountingFallback> fallback) {
  OutboundFrame f{7, false, Bytes(10, static_cast<std::uint8_t>(sequence)), sequence};
  f.chained_reference = reference;
  f.fallback = std::move(fallback);
  return f;
}

// The chained payload goes to a connection whose last frame written of the stream is its
// reference; after a dropped frame, or a keyframe sent again with an older sequence, the one
// against the keyframe goes instead (made only then).
TEST(OutboundQueue, AChainedUpdateGoesOnlyOnTopOfItsReference) {
  OutboundQueue q(4, 2);
  q.PushFrame({7, true, Bytes(10, 1), 1});
  auto f2 = std::make_shared<const CountingFallback>(102);
  q.PushFrame(Chained(2, 1, f2));
  ASSERT_EQ((*q.Pop()->bytes)[0], 1);
  ASSERT_EQ((*q.Pop()->bytes)[0], 2);  // on top of keyframe 1: chained
  EXPECT_EQ(f2->calls, 0);
  // Frames 3, 4, 5 pushed while the socket is busy: 3 is dropped, 4 (chained on 3) must not go.
  auto f3 = std::make_shared<const CountingFallback>(103);
  auto f4 = std::make_shared<const CountingFallback>(104);
  auto f5 = std::make_shared<const CountingFallback>(105);
  q.PushFrame(Chained(3, 2, f3));
  q.PushFrame(Chained(4, 3, f4));
  q.PushFrame(Chained(5, 4, f5));
  auto a = q.Pop();
  ASSERT_TRUE(a);
  EXPECT_EQ((*a->bytes)[0], 104) << "frame 3 was dropped: frame 4 against the keyframe";
  EXPECT_EQ(a->dropped_before, 1u);
  EXPECT_EQ(a->sequence, 4u);
  auto b = q.Pop();
  ASSERT_TRUE(b);
  EXPECT_EQ((*b->bytes)[0], 5) << "frame 4 was written: frame 5 chained";
  EXPECT_EQ(f3->calls + f5->calls, 0);
  // A keyframe sent again with an old sequence (a keyframe request): the next update goes
  // against the keyframe, whatever it is chained on.
  q.PushFrame({7, true, Bytes(10, 1), 1});
  auto f6 = std::make_shared<const CountingFallback>(106);
  q.PushFrame(Chained(6, 5, f6));
  ASSERT_EQ((*q.Pop()->bytes)[0], 1);
  ASSERT_EQ((*q.Pop()->bytes)[0], 106);
  EXPECT_EQ(q.pending_bytes(), 0u);
}

TEST(OutboundQueue, NewestFrameWinsAndTheDropIsReported) {
  OutboundQueue q(4, 2);
  EXPECT_EQ(q.PushFrame({7, false, Bytes(10, 1)}), OutboundQueue::PushResult::kQueued);
  EXPECT_EQ(q.PushFrame({7, false, Bytes(10, 2)}), OutboundQueue::PushResult::kQueued);
  EXPECT_EQ(q.PushFrame({7, false, Bytes(10, 3)}), OutboundQueue::PushResult::kReplacedOldest);
  EXPECT_EQ(q.frames_dropped(), 1u);
  EXPECT_FALSE(q.TakeKeyframeNeeded(7));
  EXPECT_EQ(q.pending_bytes(), 20u);
  auto a = q.Pop();
  ASSERT_TRUE(a);
  EXPECT_EQ((*a->bytes)[0], 2);
  EXPECT_EQ(a->dropped_before, 1u);
  auto b = q.Pop();
  ASSERT_TRUE(b);
  EXPECT_EQ((*b->bytes)[0], 3);
  EXPECT_EQ(b->dropped_before, 0u);
  EXPECT_FALSE(q.Pop());
  EXPECT_TRUE(q.empty());
  EXPECT_EQ(q.pending_bytes(), 0u);
}

TEST(OutboundQueue, APendingKeyframeIsKeptAndANewOneSupersedesAll) {
  OutboundQueue q(4, 2);
  q.PushFrame({7, true, Bytes(10, 1)});
  q.PushFrame({7, false, Bytes(10, 2)});
  EXPECT_EQ(q.PushFrame({7, false, Bytes(10, 3)}), OutboundQueue::PushResult::kReplacedOldest);
  auto a = q.Pop();  // the keyframe survived; update 2 was dropped
  ASSERT_TRUE(a);
  EXPECT_EQ((*a->bytes)[0], 1);
  EXPECT_EQ(a->dropped_before, 1u);
  q.PushFrame({7, false, Bytes(10, 4)});
  q.PushFrame({7, true, Bytes(10, 5)});  // supersedes 3 and 4
  auto b = q.Pop();
  ASSERT_TRUE(b);
  EXPECT_EQ((*b->bytes)[0], 5);
  EXPECT_EQ(b->dropped_before, 2u);  // 3 and 4
  EXPECT_FALSE(q.Pop());
  // Only keyframes pending and one more arrives: the dropped keyframe is reported as needed.
  OutboundQueue k(4, 1);
  k.PushFrame({9, true, Bytes(1, 1)});
  k.PushFrame({9, false, Bytes(1, 2)});
  EXPECT_TRUE(k.TakeKeyframeNeeded(9));
}

TEST(OutboundQueue, ControlIsOrderedBoundedAndFirst) {
  OutboundQueue q(2, 2);
  q.PushFrame({1, false, Bytes(1, 9)});
  EXPECT_EQ(q.PushControl(Bytes(1, 1)), OutboundQueue::PushResult::kQueued);
  EXPECT_EQ(q.PushControl(Bytes(1, 2)), OutboundQueue::PushResult::kQueued);
  EXPECT_EQ(q.PushControl(Bytes(1, 3)), OutboundQueue::PushResult::kOverflow);
  EXPECT_EQ((*q.Pop()->bytes)[0], 1);
  EXPECT_EQ((*q.Pop()->bytes)[0], 2);
  auto f = q.Pop();
  ASSERT_TRUE(f);
  EXPECT_TRUE(f->is_frame);
}

TEST(OutboundQueue, MemoryStaysBoundedHoweverManyFramesArrive) {
  OutboundQueue q(8, 2);
  for (int i = 0; i < 100000; ++i)
    q.PushFrame({static_cast<std::uint32_t>(i % 3), false, Bytes(1000, 0)});
  EXPECT_LE(q.pending_bytes(), 3u * 2u * 1000u);
  EXPECT_EQ(q.frames_dropped(), 100000u - 6u);
}

TEST(OutboundQueue, StreamsTakeTurnsAndCanBeDropped) {
  OutboundQueue q(8, 4);
  for (int i = 0; i < 3; ++i) {
    q.PushFrame({1, false, Bytes(1, 10)});
    q.PushFrame({2, false, Bytes(1, 20)});
  }
  std::vector<std::uint32_t> order;
  for (int i = 0; i < 4; ++i) order.push_back(q.Pop()->stream_id);
  EXPECT_EQ(order, (std::vector<std::uint32_t>{1, 2, 1, 2}));
  q.DropStream(1);
  auto last = q.Pop();
  ASSERT_TRUE(last);
  EXPECT_EQ(last->stream_id, 2u);
  EXPECT_FALSE(q.Pop());
  EXPECT_EQ(q.pending_bytes(), 0u);
}

// Flow control: with a window, at most W frames of a stream are written and unacknowledged; the
// next wait (newest wins) until an acknowledgement, which covers every frame up to its sequence.
TEST(OutboundQueue, TheWindowHoldsFramesUntilAcknowledged) {
  OutboundQueue q(4, 2);
  q.SetFrameWindow(2);
  for (std::uint8_t i = 1; i <= 2; ++i) q.PushFrame({7, false, Bytes(10, i), i});
  ASSERT_TRUE(q.Pop());
  ASSERT_TRUE(q.Pop());
  EXPECT_EQ(q.in_flight(7), 2u);
  for (std::uint8_t i = 3; i <= 6; ++i) q.PushFrame({7, false, Bytes(10, i), i});
  EXPECT_FALSE(q.Pop());  // the window is full
  EXPECT_FALSE(q.empty());
  // Control messages are not held by the window.
  q.PushControl(Bytes(3, 99));
  auto control = q.Pop();
  ASSERT_TRUE(control);
  EXPECT_FALSE(control->is_frame);
  EXPECT_TRUE(q.Acknowledge(7, 1));
  auto next = q.Pop();  // newest wins while waiting: 3 and 4 were dropped
  ASSERT_TRUE(next);
  EXPECT_EQ(next->sequence, 5u);
  EXPECT_EQ(next->dropped_before, 2u);
  EXPECT_FALSE(q.Pop());
  EXPECT_TRUE(q.Acknowledge(7, 5));  // covers 2 and 5
  EXPECT_EQ(q.in_flight(7), 0u);
  auto last = q.Pop();
  ASSERT_TRUE(last);
  EXPECT_EQ(last->sequence, 6u);
}

TEST(OutboundQueue, AcknowledgementsOfFramesNeverWrittenAreRefused) {
  OutboundQueue q(4, 2);
  q.SetFrameWindow(2);
  EXPECT_FALSE(q.Acknowledge(7, 1));  // nothing of stream 7 yet
  q.PushFrame({7, false, Bytes(10, 1), 10});
  EXPECT_FALSE(q.Acknowledge(7, 10));  // queued, not written
  ASSERT_TRUE(q.Pop());
  EXPECT_FALSE(q.Acknowledge(7, 11));  // the future
  EXPECT_FALSE(q.Acknowledge(8, 10));  // another stream
  EXPECT_EQ(q.in_flight(7), 1u);
  EXPECT_TRUE(q.Acknowledge(7, 10));
  EXPECT_TRUE(q.Acknowledge(7, 3));  // older than one acknowledged: changes nothing, no fault
  EXPECT_EQ(q.in_flight(7), 0u);
  // A keyframe sent again with an old sequence is freed by an ack of that sequence.
  q.PushFrame({7, true, Bytes(10, 1), 4});
  ASSERT_TRUE(q.Pop());
  EXPECT_EQ(q.in_flight(7), 1u);
  EXPECT_TRUE(q.Acknowledge(7, 4));
  EXPECT_EQ(q.in_flight(7), 0u);
  // A new subscription starts with an empty window.
  q.PushFrame({7, false, Bytes(10, 1), 12});
  q.PushFrame({7, false, Bytes(10, 1), 13});
  ASSERT_TRUE(q.Pop());
  ASSERT_TRUE(q.Pop());
  q.PushFrame({7, false, Bytes(10, 1), 14});
  EXPECT_FALSE(q.Pop());
  q.ResetFrameWindow(7);
  EXPECT_EQ(q.in_flight(7), 0u);
  EXPECT_TRUE(q.Pop());
  // A sequence dropped before it was written (newest wins): an ack of it frees only what was
  // written at or below it, and the future is still refused.
  q.PushFrame({7, false, Bytes(10, 1), 15});
  q.PushFrame({7, false, Bytes(10, 1), 16});
  q.PushFrame({7, false, Bytes(10, 1), 17});  // 15 dropped: 16 and 17 wait
  ASSERT_TRUE(q.Pop());                       // 16
  EXPECT_EQ(q.in_flight(7), 2u);              // 14 and 16
  EXPECT_TRUE(q.Acknowledge(7, 15));          // frees 14 only
  EXPECT_EQ(q.in_flight(7), 1u);
  EXPECT_FALSE(q.Acknowledge(7, 17));  // queued, not written
  EXPECT_TRUE(q.Acknowledge(7, 16));
  EXPECT_EQ(q.in_flight(7), 0u);
}

// One stream's window narrowed (the link limits it, session/frame_window.h): one frame in
// flight for it, the connection's window for the others; a new subscription widens it again.
TEST(OutboundQueue, AStreamWindowNarrowsOneStreamOnly) {
  OutboundQueue q(4, 2);
  q.SetFrameWindow(2);
  q.SetStreamWindow(7, 1);
  for (std::uint8_t i = 1; i <= 2; ++i) {
    q.PushFrame({7, false, Bytes(10, i), i});
    q.PushFrame({8, false, Bytes(10, i), i});
  }
  int written7 = 0, written8 = 0;
  while (auto item = q.Pop()) (item->stream_id == 7 ? written7 : written8)++;
  EXPECT_EQ(written7, 1);
  EXPECT_EQ(written8, 2);
  EXPECT_TRUE(q.Acknowledge(7, 1));
  auto next = q.Pop();
  ASSERT_TRUE(next);
  EXPECT_EQ(next->stream_id, 7u);
  EXPECT_EQ(next->sequence, 2u);
  // Wider than the connection's window when asked (a viewer far ahead of the stream with sparse
  // acks: session/frame_window.h): 5 for stream 8.
  q.SetStreamWindow(8, 5);
  for (std::uint8_t i = 3; i <= 4; ++i) q.PushFrame({8, false, Bytes(10, i), i});
  ASSERT_TRUE(q.Pop());
  EXPECT_EQ(q.in_flight(8), 3u);
  // A new subscription: the connection's window again.
  q.ResetFrameWindow(7);
  q.PushFrame({7, false, Bytes(10, 3), 3});
  q.PushFrame({7, false, Bytes(10, 4), 4});
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(q.Pop());  // stream 8's last and stream 7's two
  EXPECT_FALSE(q.Pop());
  EXPECT_EQ(q.in_flight(7), 2u);
}

// A narrowed stream with a lead of 3: updates within 3 frames of the next keyframe wait, and
// the keyframe replaces them; an update offered again (the stream does so when the pose
// holds) goes once the lead no longer holds it, and never twice.
TEST(OutboundQueue, ALeadKeepsTheLinkFreeForTheKeyframe) {
  OutboundQueue q(4, 2);
  q.SetFrameWindow(2);
  q.SetStreamWindow(7, 1, 3);
  OutboundFrame far{7, false, Bytes(10, 1), 1};
  far.frames_to_keyframe = 5;
  q.PushFrame(far);
  auto first = q.Pop();
  ASSERT_TRUE(first);
  EXPECT_TRUE(q.Acknowledge(7, 1));
  OutboundFrame near{7, false, Bytes(10, 2), 2};
  near.frames_to_keyframe = 3;
  q.PushFrame(near);
  EXPECT_FALSE(q.Pop());  // held back for the keyframe
  q.PushFrame({7, true, Bytes(20, 3), 5});
  auto key = q.Pop();
  ASSERT_TRUE(key);
  EXPECT_TRUE(key->keyframe);
  EXPECT_EQ(key->dropped_before, 1u);
  EXPECT_TRUE(q.Acknowledge(7, 5));
  // The pose holds: no keyframe comes, and the held-back update is offered again without a
  // distance to a keyframe.
  OutboundFrame held{7, false, Bytes(10, 6), 6};
  held.frames_to_keyframe = 2;
  q.PushFrame(held);
  EXPECT_FALSE(q.Pop());
  q.PushFrame({7, false, Bytes(10, 6), 6});  // the same update again, no keyframe in sight
  auto again = q.Pop();
  ASSERT_TRUE(again);
  EXPECT_EQ(again->sequence, 6u);
  EXPECT_FALSE(q.Pop());
  EXPECT_TRUE(q.Acknowledge(7, 6));
  q.PushFrame({7, false, Bytes(10, 6), 6});  // already written: ignored
  EXPECT_FALSE(q.Pop());
  EXPECT_TRUE(q.empty());
}

// A new level's keyframe is the level's last interval keyframe, older than frames already
// written; a viewer may ack only the update after it. At one frame in flight that keyframe
// must not block the update: one such keyframe goes outside the window.
TEST(OutboundQueue, AKeyframeSentAgainDoesNotBlockANarrowWindow) {
  OutboundQueue q(4, 2);
  q.SetFrameWindow(2);
  q.SetStreamWindow(7, 1);
  q.PushFrame({7, false, Bytes(10, 1), 100});
  ASSERT_TRUE(q.Pop());
  EXPECT_TRUE(q.Acknowledge(7, 100));
  q.PushFrame({7, true, Bytes(20, 2), 60});  // the cached keyframe of another level
  q.PushFrame({7, false, Bytes(10, 3), 101});
  auto key = q.Pop();
  ASSERT_TRUE(key);
  EXPECT_TRUE(key->keyframe);
  auto update = q.Pop();  // not held by the keyframe
  ASSERT_TRUE(update);
  EXPECT_EQ(update->sequence, 101u);
  EXPECT_EQ(q.in_flight(7), 2u);
  q.PushFrame({7, true, Bytes(20, 2), 60});  // a second one while the first is out: counted
  EXPECT_FALSE(q.Pop());
  EXPECT_TRUE(q.Acknowledge(7, 101));  // covers the keyframe too
  EXPECT_EQ(q.in_flight(7), 0u);
  ASSERT_TRUE(q.Pop());
  EXPECT_EQ(q.in_flight(7), 1u);
}

TEST(OutboundQueue, NeverMoreThanTheWindowInFlightWhateverTheAcks) {
  OutboundQueue q(4, 2);
  q.SetFrameWindow(3);
  std::uint64_t sequence = 0, last_written = 0, written = 0;
  for (int round = 0; round < 200; ++round) {
    for (int i = 0; i < 5; ++i) {
      ++sequence;
      q.PushFrame({7, round % 50 == 0 && i == 0, Bytes(10, 1), sequence});
    }
    while (auto item = q.Pop()) {
      EXPECT_LE(q.in_flight(7), 3u);
      last_written = item->sequence;
      ++written;
    }
    EXPECT_LE(q.in_flight(7), 3u);
    EXPECT_FALSE(q.Acknowledge(7, sequence + 100));          // the future: refused, nothing freed
    if (round % 3 == 0) q.Acknowledge(7, last_written - 1);  // covers less
    if (round % 2 == 0) {
      EXPECT_TRUE(q.Acknowledge(7, last_written));
    }
  }
  EXPECT_GT(written, 300u);  // the acks kept it moving
  // Without a window (clients that do not acknowledge) nothing is held.
  OutboundQueue plain(4, 2);
  plain.PushFrame({7, false, Bytes(10, 1), 1});
  ASSERT_TRUE(plain.Pop());
  plain.PushFrame({7, false, Bytes(10, 1), 2});
  EXPECT_TRUE(plain.Pop());
}

// Sparse acks (a client granted sparse_acks acks only the frames asked for, FRAME flag ack):
// every frame is asked for by default; a viewer far ahead (window 4, ack_every_frame false) is
// asked for keyframes and the frame that fills the window; and when the window shrinks under
// frames written unasked, one more frame goes, asked, so that an ack always comes.
TEST(OutboundQueue, SparseAcksAskForTheFramesThatFillTheWindow) {
  OutboundQueue q(4, 2);
  q.SetFrameWindow(2, /*sparse=*/true);
  std::uint64_t seq = 0;
  auto push_pop = [&](bool keyframe = false) {
    ++seq;
    q.PushFrame({7, keyframe, Bytes(10, static_cast<std::uint8_t>(seq)), seq});
    return q.Pop();
  };
  for (int i = 0; i < 2; ++i) {
    auto f = push_pop();
    ASSERT_TRUE(f);
    EXPECT_TRUE(f->ack_requested) << "frame " << seq;
  }
  EXPECT_TRUE(q.Acknowledge(7, seq));
  q.SetStreamWindow(7, 4, 0, /*ack_every_frame=*/false);
  for (int i = 0; i < 3; ++i) {
    auto f = push_pop();
    ASSERT_TRUE(f);
    EXPECT_FALSE(f->ack_requested) << "frame " << seq;
  }
  auto fourth = push_pop();
  ASSERT_TRUE(fourth);
  EXPECT_TRUE(fourth->ack_requested);  // fills the window
  EXPECT_FALSE(push_pop());            // waits for its ack
  EXPECT_TRUE(q.Acknowledge(7, fourth->sequence));
  auto waited = q.Pop();
  ASSERT_TRUE(waited);
  EXPECT_FALSE(waited->ack_requested);
  auto key = push_pop(/*keyframe=*/true);
  ASSERT_TRUE(key);
  EXPECT_TRUE(key->ack_requested);  // keyframes always
  EXPECT_TRUE(q.Acknowledge(7, key->sequence));
  // Three written unasked, then the window shrinks to 2 with every frame asked for: one more
  // goes (asked), though the window is full, and then the window holds.
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(push_pop());
  q.SetStreamWindow(7, 0, 0, true);
  auto breaker = push_pop();
  ASSERT_TRUE(breaker);
  EXPECT_TRUE(breaker->ack_requested);
  EXPECT_FALSE(push_pop());
  EXPECT_TRUE(q.Acknowledge(7, breaker->sequence));
  EXPECT_EQ(q.in_flight(7), 0u);
  // Without sparse acks nothing is ever asked (the client acks every frame).
  OutboundQueue dense(4, 2);
  dense.SetFrameWindow(2);
  dense.PushFrame({7, true, Bytes(10, 1), 1});
  auto f = dense.Pop();
  ASSERT_TRUE(f);
  EXPECT_FALSE(f->ack_requested);
}

}  // namespace
}  // namespace handcast
