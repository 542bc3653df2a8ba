// handcast-load's outputs: the JSON summary (the fields issue 5 names, and more) and a
// self-contained HTML report whose plots gnuplot (Debian gnuplot-nox) draws as inline SVG:
// latency histogram, latency and frame rate over time, and viewers vs p99 for a ramp.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "core/status.h"
#include "load_run.h"

namespace handcast {

nlohmann::json LoadResultsJson(const LoadResults& r);

// Writes the HTML report to `path`. Without gnuplot the report still has its tables, and the
// returned status says the plots are missing (the caller warns; the figures are not lost).
Status WriteLoadReport(const LoadResults& r, const std::string& path);

}  // namespace handcast
