// A small protocol client for the integration tests: what handcast-view and handcast-send do not
// expose (PLAYBACK_CONTROL, RECORD_CONTROL, raw samples, every FRAME header and its decoded
// positions, STREAM_* messages). Built from the clients' own pieces (client_transport.h, the C++
// protocol codec, the Draco frame decoder); single-threaded: the test pumps the io_context.
#pragma once

#include <algorithm>
#include <boost/asio/io_context.hpp>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "client_transport.h"
#include "codec/frame_decoder.h"
#include "protocol/cpp/codec.h"
#include "stream_grid.h"

namespace handcast::test {

struct ReceivedFrame {
  protocol::FrameHeader header;
  bool decoded = false;
  std::vector<glm::vec3> positions_m;  // the decoded mesh after this frame
  std::chrono::steady_clock::time_point at;
};

class TestClient {
 public:
  // Connects, sends HELLO and waits for WELCOME and STREAM_LIST (nullptr and *why on failure).
  // `capabilities`: HELLO's (the default: what handcast-view asks for, root frames included).
  // `ca`: the CA file a wss:// or tls:// server is checked against (--ca).
  static constexpr std::uint32_t kViewerCapabilities =
      protocol::kCapDeltaFrames | protocol::kCapNormals | protocol::kCapStretch |
      protocol::kCapRootFrames | protocol::kCapMeshoptUpdates;
  static std::unique_ptr<TestClient> Connect(const std::string& url, std::uint8_t roles,
                                             std::string* why, const std::string& token = "",
                                             std::uint32_t capabilities = kViewerCapabilities,
                                             const std::string& ca = "") {
    auto c = std::unique_ptr<TestClient>(new TestClient());
    auto parsed = ParseClientUrl(url);
    if (!parsed.ok()) {
      *why = parsed.status().message();
      return nullptr;
    }
    parsed->ca_file = ca;
    auto t = ClientTransport::Connect(c->io_, *parsed, std::chrono::seconds(5));
    if (!t.ok()) {
      *why = t.status().message();
      return nullptr;
    }
    c->transport_ = *t;
    TestClient* self = c.get();
    c->transport_->Start(
        [self](std::span<const std::uint8_t> bytes) { self->OnMessage(bytes); },
        [self](const std::string& w) { self->closed_ = w.empty() ? "closed" : w; });
    protocol::Hello hello;
    hello.roles = roles;
    hello.capabilities = capabilities;
    hello.token = token;
    hello.client_name = "integration-test";
    c->Send(hello);
    if (!c->WaitFor([&] { return c->welcome_.has_value() && c->lists_ > 0; },
                    std::chrono::seconds(10))) {
      *why = c->errors.empty() ? "no WELCOME / STREAM_LIST (" + c->closed_ + ")"
                               : c->errors.back().text;
      return nullptr;
    }
    return c;
  }

  void Send(const protocol::Message& m) { transport_->Send(EncodeClientMessage(m)); }

  // Pumps until `done()` or the timeout; true when done.
  bool WaitFor(const std::function<bool()>& done, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!done()) {
      if (std::chrono::steady_clock::now() >= deadline || !closed_.empty()) return done();
      io_.restart();
      io_.run_for(std::chrono::milliseconds(5));
    }
    return true;
  }
  void Pump(std::chrono::milliseconds d) {
    WaitFor([] { return false; }, d);
  }

  std::uint32_t StreamId(const std::string& name) const {
    for (const auto& s : streams)
      if (s.name == name) return s.stream_id;
    return 0;
  }
  const protocol::StreamInfo* Stream(const std::string& name) const {
    for (const auto& s : streams)
      if (s.name == name) return &s;
    return nullptr;
  }
  void Subscribe(std::uint32_t id, int lod = 0) {
    protocol::Subscribe s;
    s.stream_id = id;
    s.lod = static_cast<std::uint8_t>(lod);
    Send(s);
  }
  void Control(std::uint32_t id, protocol::PlaybackAction action, double value = 0.0) {
    Send(protocol::PlaybackControl{id, action, value});
  }
  // Waits for an ERROR with `code` (after `from` errors); returns its text or "".
  std::string WaitForError(protocol::ErrorCode code, std::size_t from = 0,
                           std::chrono::milliseconds timeout = std::chrono::seconds(5)) {
    std::string text;
    WaitFor(
        [&] {
          for (std::size_t i = from; i < errors.size(); ++i)
            if (errors[i].code == code) return text = errors[i].text, true;
          return false;
        },
        timeout);
    return text;
  }
  const std::string& closed() const { return closed_; }
  void Close() {
    transport_->Close();
    Pump(std::chrono::milliseconds(50));
  }

  std::vector<protocol::StreamInfo>
      streams;  // the current list (STREAM_LIST + ADVERTISE - REMOVED)
  std::vector<protocol::StreamAdvertise> adverts;  // every STREAM_ADVERTISE, in order
  std::vector<std::uint32_t> removed;              // every STREAM_REMOVED id
  std::vector<protocol::Error> errors;
  std::vector<protocol::PlaybackState> playback;
  std::vector<std::string> statuses;  // STATUS texts (with capability status)
  std::vector<std::chrono::steady_clock::time_point> playback_at;
  std::vector<ReceivedFrame> frames;
  bool keep_positions = true;

 private:
  TestClient() = default;
  void OnMessage(std::span<const std::uint8_t> bytes) {
    protocol::ErrorCode code;
    if (bytes.size() > 2 && bytes[2] == static_cast<std::uint8_t>(protocol::MessageType::kFrame)) {
      auto fv = protocol::DecodeFrameView(bytes, &code);
      if (!fv.ok()) return;
      ReceivedFrame f;
      f.header = fv->header;
      f.at = std::chrono::steady_clock::now();
      auto it = decoders_.find(fv->header.stream_id);
      if (it == decoders_.end()) {
        // The decoder takes the stream's grid from its record (the list comes first).
        const auto info = std::find_if(
            streams.begin(), streams.end(),
            [&](const protocol::StreamInfo& s) { return s.stream_id == fv->header.stream_id; });
        it = decoders_
                 .emplace(fv->header.stream_id,
                          info == streams.end() ? FrameDecoder() : DecoderFor(*info))
                 .first;
      }
      FrameDecoder& d = it->second;
      auto kind = d.DecodeFramePayload(fv->payload, fv->header.root, fv->header.sequence);
      f.decoded = kind.ok();
      if (f.decoded && keep_positions) f.positions_m = d.frame().positions_m;
      frames.push_back(std::move(f));
      return;
    }
    auto m = protocol::DecodeMessage(bytes, &code);
    if (!m.ok()) return;
    if (auto* w = std::get_if<protocol::Welcome>(&*m))
      welcome_ = *w;
    else if (auto* l = std::get_if<protocol::StreamList>(&*m)) {
      streams = l->streams;
      ++lists_;
    } else if (auto* a = std::get_if<protocol::StreamAdvertise>(&*m)) {
      adverts.push_back(*a);
      std::erase_if(streams, [&](const protocol::StreamInfo& s) {
        return s.stream_id == a->stream.stream_id;
      });
      streams.push_back(a->stream);
    } else if (auto* r = std::get_if<protocol::StreamRemoved>(&*m)) {
      removed.push_back(r->stream_id);
      std::erase_if(streams,
                    [&](const protocol::StreamInfo& s) { return s.stream_id == r->stream_id; });
    } else if (auto* e = std::get_if<protocol::Error>(&*m)) {
      errors.push_back(*e);
    } else if (auto* st = std::get_if<protocol::StatusReport>(&*m)) {
      statuses.push_back(st->text);
    } else if (auto* p = std::get_if<protocol::PlaybackState>(&*m)) {
      playback.push_back(*p);
      playback_at.push_back(std::chrono::steady_clock::now());
    }
  }

  boost::asio::io_context io_;
  std::shared_ptr<ClientTransport> transport_;
  std::optional<protocol::Welcome> welcome_;
  int lists_ = 0;
  std::string closed_;
  std::map<std::uint32_t, FrameDecoder> decoders_;
};

}  // namespace handcast::test
