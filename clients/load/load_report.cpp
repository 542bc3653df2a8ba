#include "load_report.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/file_io.h"

namespace handcast {

namespace {

nlohmann::json Latency(const LatencySummary& s) {
  return {{"p50", s.p50}, {"p90", s.p90},   {"p99", s.p99},    {"p999", s.p999},
          {"max", s.max}, {"mean", s.mean}, {"count", s.count}};
}

std::string Html(std::string s) {
  std::string out;
  for (char c : s) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else
      out += c;
  }
  return out;
}

std::string Fixed(double v, int digits = 2) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// The SVG element of a file gnuplot wrote (its XML prolog and doctype dropped).
std::string InlineSvg(const std::string& path) {
  auto text = ReadFileToString(path);
  if (!text.ok()) return "";
  const std::size_t at = text->find("<svg");
  return at == std::string::npos ? "" : text->substr(at);
}

}  // namespace

nlohmann::json LoadResultsJson(const LoadResults& r) {
  nlohmann::json j = {
      {"url", r.options.url},
      {"transport", r.websocket ? "websocket" : "tcp"},
      {"streams", r.options.streams},
      {"lod", r.options.lod},
      {"viewers", r.viewers_connected},
      {"viewers_requested", r.options.viewers},
      {"seconds", r.measured_s},
      {"stream_fps", r.stream_fps},
      {"frames_received", r.frames_received},
      {"frames_dropped", r.frames_dropped},
      {"keyframes", r.keyframes},
      {"errors", r.errors},
      {"latency_ms", Latency(Summarise(r.latency))},
      {"latency_decoded_ms", Latency(Summarise(r.latency_decoded))},
      {"server_receipt_to_send_ms", Latency(Summarise(r.server))},
      {"connection_setup_ms", Latency(Summarise(r.setup))},
      {"transport_open_ms", Latency(Summarise(r.open))},
      {"fps_per_viewer", {{"min", r.fps_min}, {"median", r.fps_median}, {"max", r.fps_max}}},
      {"bytes_per_second", r.bytes_per_second},
      {"bytes_per_frame",
       r.frames_received ? static_cast<double>(r.bytes) / static_cast<double>(r.frames_received)
                         : 0.0},
      {"frames_decoded", r.frames_decoded},
      {"decode_failures", r.decode_failures},
      {"vertices", r.vertices},
      {"lod_switches", r.lod_switches},
      {"viewers_at_lod", r.viewers_at_lod},
      {"server_rss_mb",
       {{"start", r.server_rss_mb_start},
        {"peak", r.server_rss_mb_peak},
        {"end", r.server_rss_mb_end}}},
      {"publishers", r.publishers_connected},
      {"samples_sent", r.samples_sent},
      {"cpu_percent",
       {{"tester", r.cpu_tester_percent},
        {"server", r.cpu_server_percent},
        {"machine", r.cpu_machine_percent}}},
  };
  nlohmann::json errors = nlohmann::json::object();
  for (const auto& [why, n] : r.errors_by_reason) errors[why] = n;
  j["errors_by_reason"] = errors;
  if (r.options.ramp > 0) {
    nlohmann::json steps = nlohmann::json::array();
    for (const auto& s : r.steps)
      steps.push_back({{"viewers", s.viewers},
                       {"connected", s.connected},
                       {"latency_ms", Latency(s.latency)},
                       {"fps_min", s.fps_min},
                       {"fps_median", s.fps_median},
                       {"dropped", s.dropped},
                       {"held", s.held},
                       {"cpu_percent",
                        {{"server", s.cpu_server_percent},
                         {"tester", s.cpu_tester_percent},
                         {"machine", s.cpu_machine_percent}}}});
    j["ramp"] = {{"step_viewers", r.options.ramp},
                 {"step_seconds", r.options.step_s},
                 {"threshold_ms", r.options.threshold_ms},
                 {"fps_ratio", r.options.fps_ratio},
                 {"steps", steps},
                 {"capacity", r.capacity}};
  }
  nlohmann::json series = nlohmann::json::array();
  for (const auto& s : r.seconds)
    series.push_back({{"t", s.t_s},
                      {"viewers", s.viewers_connected},
                      {"fps_per_viewer", s.fps_per_viewer},
                      {"p50_ms", s.latency.p50},
                      {"p99_ms", s.latency.p99},
                      {"dropped", s.dropped},
                      {"bytes", s.bytes}});
  j["per_second"] = series;
  return j;
}

Status WriteLoadReport(const LoadResults& r, const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  char tmpl[] = "/tmp/handcast-load-XXXXXX";
  if (!mkdtemp(tmpl)) return IoError("cannot make a temporary folder for the plots");
  const fs::path dir(tmpl);

  // Data for gnuplot: the histogram re-binned on a log scale (20 bins per decade, counts per bin),
  // the per-second series, the ramp.
  {
    std::ofstream h(dir / "hist.dat");
    const auto buckets = r.latency.Buckets();
    if (!buckets.empty()) {
      const double lo = std::floor(20.0 * std::log10(std::max(
                                              1.0, static_cast<double>(buckets.front().low_us)))) /
                        20.0;
      const double hi = std::log10(static_cast<double>(buckets.back().high_us) + 1.0);
      const int bins = std::max(1, static_cast<int>(std::ceil((hi - lo) * 20.0)));
      std::vector<double> count(static_cast<std::size_t>(bins), 0.0);
      for (const auto& b : buckets) {
        const double mid = 0.5 * static_cast<double>(b.low_us + b.high_us);
        const int i =
            std::clamp(static_cast<int>((std::log10(std::max(1.0, mid)) - lo) * 20.0), 0, bins - 1);
        count[static_cast<std::size_t>(i)] += static_cast<double>(b.count);
      }
      for (int i = 0; i < bins; ++i) {
        const double a = std::pow(10.0, lo + i / 20.0) / 1000.0,
                     b = std::pow(10.0, lo + (i + 1) / 20.0) / 1000.0;
        h << std::sqrt(a * b) << ' ' << a << ' ' << b << ' ' << count[static_cast<std::size_t>(i)]
          << '\n';
      }
    }
    std::ofstream s(dir / "series.dat");
    for (const auto& x : r.seconds)
      s << x.t_s << ' ' << x.latency.p50 << ' ' << x.latency.p99 << ' ' << x.fps_per_viewer << ' '
        << x.viewers_connected << ' ' << x.dropped << '\n';
    std::ofstream m(dir / "ramp.dat");
    for (const auto& x : r.steps)
      m << x.viewers << ' ' << x.latency.p50 << ' ' << x.latency.p99 << ' ' << x.fps_median << '\n';
  }
  const LatencySummary lat = Summarise(r.latency);
  std::ostringstream gp;
  gp << "set terminal svg size 900,380 dynamic font 'sans,12' background rgb 'white'\n"
     << "set grid\nset key top left\n"
     << "set output '" << (dir / "hist.svg").string() << "'\n"
     << "set title 'Latency, sample capture to received (" << r.latency.count() << " frames)'\n"
     << "set logscale x\nset xlabel 'ms'\nset ylabel 'frames'\nset style fill solid 0.6\n"
     << "set arrow 1 from " << lat.p50 << ", graph 0 to " << lat.p50
     << ", graph 1 nohead lc rgb '#22aa77' dt 2\n"
     << "set arrow 2 from " << lat.p99 << ", graph 0 to " << lat.p99
     << ", graph 1 nohead lc rgb '#cc3333' dt 2\n"
     << "set label 1 'p50 " << Fixed(lat.p50) << "' at " << lat.p50 << ", graph 0.95 offset 0.5,0\n"
     << "set label 2 'p99 " << Fixed(lat.p99) << "' at " << lat.p99 << ", graph 0.88 offset 0.5,0\n"
     << "plot '" << (dir / "hist.dat").string()
     << "' using 1:4:2:3 with boxes lc rgb '#4477aa' notitle\n"
     << "unset arrow\nunset label\nunset logscale x\nunset style\n"
     << "set output '" << (dir / "series.svg").string() << "'\n"
     << "set title 'Latency and frame rate over time'\nset xlabel 'seconds'\nset ylabel 'latency "
        "ms'\n"
     << "set y2label 'frames/s per viewer, viewers / 10'\nset y2tics\nset ytics nomirror\n"
     << "plot '" << (dir / "series.dat").string()
     << "' using 1:2 with lines lw 2 lc rgb '#22aa77' title 'p50',"
     << " '' using 1:3 with lines lw 2 lc rgb '#cc3333' title 'p99',"
     << " '' using 1:4 axes x1y2 with lines lc rgb '#4477aa' title 'fps per viewer',"
     << " '' using 1:($5/10) axes x1y2 with steps lc rgb '#888888' title 'viewers / 10'\n";
  if (!r.steps.empty() && r.options.ramp > 0) {
    gp << "set output '" << (dir / "ramp.svg").string() << "'\n"
       << "set title 'Ramp: viewers vs latency (threshold " << Fixed(r.options.threshold_ms, 1)
       << " ms)'\n"
       << "set xlabel 'viewers'\nset ylabel 'latency ms'\nset y2label 'median fps per viewer'\n"
       << "set arrow 3 from graph 0, first " << r.options.threshold_ms << " to graph 1, first "
       << r.options.threshold_ms << " nohead lc rgb '#cc3333' dt 2\n"
       << "plot '" << (dir / "ramp.dat").string()
       << "' using 1:3 with linespoints lw 2 lc rgb '#cc3333' title 'p99',"
       << " '' using 1:2 with linespoints lc rgb '#22aa77' title 'p50',"
       << " '' using 1:4 axes x1y2 with linespoints lc rgb '#4477aa' title 'median fps'\n";
  }
  {
    std::ofstream script(dir / "plots.gp");
    script << gp.str();
  }
  const bool have_gnuplot = std::system("command -v gnuplot >/dev/null 2>&1") == 0;
  bool plotted = false;
  if (have_gnuplot) {
    const std::string cmd =
        "gnuplot '" + (dir / "plots.gp").string() + "' 2>'" + (dir / "gnuplot.err").string() + "'";
    plotted = std::system(cmd.c_str()) == 0;
  }
  std::string gnuplot_error;
  if (have_gnuplot && !plotted) {
    auto err = ReadFileToString((dir / "gnuplot.err").string());
    if (err.ok()) gnuplot_error = err->substr(0, err->find('\n', 200));
  }

  const LatencySummary dec = Summarise(r.latency_decoded), srv = Summarise(r.server),
                       setup = Summarise(r.setup), open = Summarise(r.open);
  std::ostringstream html;
  html << "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>handcast-load "
          "report</title>\n"
       << "<style>body{font-family:sans-serif;max-width:960px;margin:2em auto;color:#222}"
       << "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px "
          "10px;text-align:right}"
       << "th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}.bad{color:#c33}.ok{"
          "color:#2a7}</style>\n"
       << "</head><body>\n<h1>handcast-load</h1>\n<p>" << Html(r.options.url) << " — "
       << (r.websocket ? "WebSocket" : "TCP") << ", stream(s) "
       << Html(nlohmann::json(r.options.streams).dump()) << ", level of detail " << r.options.lod
       << ", " << r.viewers_connected << " of " << r.options.viewers << " viewers connected, "
       << Fixed(r.measured_s, 1) << " s measured, streams at " << Fixed(r.stream_fps, 1)
       << " frames/s.</p>\n"
       << "<table><tr><th>latency "
          "(ms)</th><th>p50</th><th>p90</th><th>p99</th><th>p99.9</th><th>max</th><th>samples</"
          "th></tr>\n";
  auto row = [&](const char* name, const LatencySummary& s) {
    html << "<tr><td>" << name << "</td><td>" << Fixed(s.p50) << "</td><td>" << Fixed(s.p90)
         << "</td><td>" << Fixed(s.p99) << "</td><td>" << Fixed(s.p999) << "</td><td>"
         << Fixed(s.max) << "</td><td>" << s.count << "</td></tr>\n";
  };
  row("capture → received", lat);
  row("capture → decoded", dec);
  row("server receipt → send", srv);
  row("connection setup", setup);
  row("transport open (TCP, TLS, upgrade)", open);
  html << "</table>\n<table><tr><th>figure</th><th>value</th></tr>\n"
       << "<tr><td>frames received</td><td>" << r.frames_received << "</td></tr>\n"
       << "<tr><td>frames dropped (server skipped)</td><td>" << r.frames_dropped << "</td></tr>\n"
       << "<tr><td>errors</td><td>" << r.errors << "</td></tr>\n"
       << "<tr><td>frames/s per viewer: min / median / max</td><td>" << Fixed(r.fps_min, 1) << " / "
       << Fixed(r.fps_median, 1) << " / " << Fixed(r.fps_max, 1) << "</td></tr>\n"
       << "<tr><td>received MB/s</td><td>" << Fixed(r.bytes_per_second / 1e6, 1) << "</td></tr>\n"
       << "<tr><td>CPU: tester / server (% of one core) / machine (% of all)</td><td>"
       << Fixed(r.cpu_tester_percent, 0) << " / "
       << (r.cpu_server_percent >= 0 ? Fixed(r.cpu_server_percent, 0) : std::string("n/a")) << " / "
       << Fixed(r.cpu_machine_percent, 0) << "</td></tr>\n";
  if (r.options.server_pid > 0)
    html << "<tr><td>server RSS MB: start / peak / end</td><td>" << Fixed(r.server_rss_mb_start, 1)
         << " / " << Fixed(r.server_rss_mb_peak, 1) << " / " << Fixed(r.server_rss_mb_end, 1)
         << "</td></tr>\n";
  if (r.options.ramp > 0)
    html << "<tr><td>capacity (p99 &lt; " << Fixed(r.options.threshold_ms, 1)
         << " ms, median fps ≥ " << Fixed(100.0 * r.options.fps_ratio, 0)
         << " % of the stream's)</td><td>" << r.capacity << " viewers</td></tr>\n";
  html << "</table>\n";
  for (const auto& [why, n] : r.errors_by_reason)
    html << "<p class=\"bad\">" << n << " × " << Html(why) << "</p>\n";
  if (plotted) {
    html << InlineSvg((dir / "hist.svg").string()) << "\n"
         << InlineSvg((dir / "series.svg").string()) << "\n";
    if (r.options.ramp > 0) html << InlineSvg((dir / "ramp.svg").string()) << "\n";
  } else {
    html << "<p class=\"bad\">No plots: "
         << (have_gnuplot ? "gnuplot failed: " + Html(gnuplot_error)
                          : "gnuplot is not installed (apt-get install gnuplot-nox)")
         << ".</p>\n";
  }
  if (r.options.ramp > 0) {
    html << "<table><tr><th>viewers</th><th>connected</th><th>p50 ms</th><th>p99 ms</th><th>median "
            "fps</th><th>min fps</th><th>dropped</th><th>CPU % server / tester / "
            "machine</th><th>held</th></tr>\n";
    for (const auto& s : r.steps)
      html << "<tr><td>" << s.viewers << "</td><td>" << s.connected << "</td><td>"
           << Fixed(s.latency.p50) << "</td><td>" << Fixed(s.latency.p99) << "</td><td>"
           << Fixed(s.fps_median, 1) << "</td><td>" << Fixed(s.fps_min, 1) << "</td><td>"
           << s.dropped << "</td><td>" << Fixed(s.cpu_server_percent, 0) << " / "
           << Fixed(s.cpu_tester_percent, 0) << " / " << Fixed(s.cpu_machine_percent, 0)
           << "</td><td class=\"" << (s.held ? "ok\">yes" : "bad\">no") << "</td></tr>\n";
    html << "</table>\n";
  }
  html << "</body></html>\n";
  fs::remove_all(dir, ec);
  HANDCAST_RETURN_IF_ERROR(WriteFileAtomically(path, html.str()));
  if (!plotted)
    return Unsupported(
        have_gnuplot
            ? "gnuplot failed (" + gnuplot_error + "); the report has tables only"
            : "gnuplot is not installed (apt-get install gnuplot-nox); the report has tables only");
  return Status::Ok();
}

}  // namespace handcast
