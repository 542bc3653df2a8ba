#include "deform/rig_setup.h"

#include <cmath>

#include "weights/weight_cache.h"

namespace handcast {
namespace {

StatusOr<double> Number(const nlohmann::json& section, const char* key, const std::string& where,
                        double lo, double hi) {
  const auto& v = section[key];
  if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < lo ||
      v.get<double>() > hi)
    return InvalidArgument(where + "." + key + ": expected a number in [" + std::to_string(lo) +
                           ", " + std::to_string(hi) + "]");
  return v.get<double>();
}

}  // namespace

StatusOr<RigStageConfig> ReadRigStageConfig(const RigConfig& config) {
  RigStageConfig out;
  const nlohmann::json& doc = config.sections;
  const std::string file = config.path.empty() ? config.asset : config.path;
  if (doc.contains("heat")) {
    const auto& h = doc["heat"];
    const std::string where = file + ": heat";
    if (!h.is_object()) return InvalidArgument(where + ": expected an object");
    if (h.contains("c")) {
      HANDCAST_ASSIGN_OR_RETURN(out.heat.heat_c, Number(h, "c", where, 1e-6, 1e6));
    }
    if (h.contains("min_weight")) {
      HANDCAST_ASSIGN_OR_RETURN(double mw, Number(h, "min_weight", where, 0.0, 0.49));
      out.heat.min_weight = static_cast<float>(mw);
    }
    if (h.contains("visibility")) {
      if (!h["visibility"].is_boolean())
        return InvalidArgument(where + ".visibility: expected true or false");
      out.heat.visibility = h["visibility"].get<bool>();
    }
  }
  if (doc.contains("subdiv")) {
    const auto& s = doc["subdiv"];
    const std::string where = file + ": subdiv";
    if (!s.is_object()) return InvalidArgument(where + ": expected an object");
    if (s.contains("level")) {
      if (!s["level"].is_number_integer() || s["level"].get<int>() < 0 || s["level"].get<int>() > 4)
        return InvalidArgument(where + ".level: expected an integer 0..4");
      out.subdiv_level = s["level"].get<int>();
    }
  }
  if (doc.contains("wrinkles")) {
    const auto& w = doc["wrinkles"];
    const std::string where = file + ": wrinkles";
    if (!w.is_object()) return InvalidArgument(where + ": expected an object");
    if (w.contains("curves")) {
      if (!w["curves"].is_string())
        return InvalidArgument(where + ".curves: expected a path to a curve file");
      HANDCAST_ASSIGN_OR_RETURN(WrinkleCurveSet curves,
                                LoadWrinkleCurves(config.Resolve(w["curves"].get<std::string>())));
      out.curves = std::move(curves);
    }
    if (w.contains("wires_m")) {
      HANDCAST_ASSIGN_OR_RETURN(double m, Number(w, "wires_m", where, 0.0, 64.0));
      out.wrinkle.wires_exponent = static_cast<float>(m);
    }
    if (w.contains("compression_onset")) {
      HANDCAST_ASSIGN_OR_RETURN(double c, Number(w, "compression_onset", where, 0.0, 0.5));
      out.wrinkle.compression_onset = static_cast<float>(c);
    }
    if (w.contains("r_min_m")) {
      HANDCAST_ASSIGN_OR_RETURN(double r, Number(w, "r_min_m", where, 0.0, 0.05));
      out.r_min_override_m = static_cast<float>(r);
    }
  }
  return out;
}

StatusOr<SkinWeights> ResolveSkinWeights(const Rig& rig, WeightSource source,
                                         const BoneHeatOptions& heat, const std::string& cache_dir,
                                         const ProgressFn& progress, bool* from_cache) {
  if (from_cache) *from_cache = false;
  if (source == WeightSource::kArtist) {
    if (!rig.artist_weights)
      return InvalidArgument(
          rig.source +
          ": artist weights requested, but the rig has no artist weights (use heat weights)");
    return *rig.artist_weights;
  }
  return LoadOrComputeBoneHeatWeights(rig.mesh, rig.skeleton, heat, cache_dir, progress,
                                      from_cache);
}

}  // namespace handcast
