// The report page: every number formatted for reading (readable.h), plots drawn as inline SVG,
// the 3D view's data as base64 arrays beside the embedded viewer script.
#include "pipeline/report/report_html.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <sstream>

#include "pipeline/core/readable.h"

namespace s2m::report {

namespace {

using Format = std::function<std::string(double)>;

std::string num(double v, int decimals = 1) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string esc(const std::string& s) { return html_escape(s); }

// A whitened residual: an edge of the spanning tree starts at 0 up to rounding (1e-14).
std::string residual(double v) { return v < 5e-4 ? "0" : significant(v); }

// "–" for an unknown value (the data's -1).
std::string or_dash(double v, const Format& f) { return v < 0 || !std::isfinite(v) ? "\u2013" : f(v); }

// Axis ticks at 1, 2 or 5 x a power of ten, about `count` of them over [lo, hi].
std::vector<double> ticks(double lo, double hi, int count) {
  std::vector<double> out;
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / count;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  double step = power;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * power;
    if (step >= raw) break;
  }
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * step; t += step)
    out.push_back(std::fabs(t) < 1e-12 * step ? 0 : t);
  return out;
}

// A plot frame: x and y ranges mapped into a w x h SVG with margins for the tick labels.
struct Frame {
  double w = 560, h = 240, left = 64, right = 16, top = 14, bottom = 40;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  double x(double v) const { return left + (v - x0) / (x1 - x0) * (w - left - right); }
  double y(double v) const { return h - bottom - (v - y0) / (y1 - y0) * (h - top - bottom); }
};

std::string svg_open(const Frame& f, const std::string& label) {
  return "<svg class=\"plot\" viewBox=\"0 0 " + num(f.w, 0) + " " + num(f.h, 0) + "\" width=\"" +
         num(f.w, 0) + "\" height=\"" + num(f.h, 0) + "\" role=\"img\" aria-label=\"" + esc(label) + "\">";
}

std::string axes(const Frame& f, const Format& x_label, const Format& y_label, const std::string& x_title,
                 const std::string& y_title, bool x_ticks = true) {
  std::string out = "<g class=\"axes\">";
  for (double t : ticks(f.y0, f.y1, 4)) {
    out += "<line x1=\"" + num(f.left) + "\" x2=\"" + num(f.w - f.right) + "\" y1=\"" + num(f.y(t)) +
           "\" y2=\"" + num(f.y(t)) + "\" class=\"grid\"/>";
    out += "<text x=\"" + num(f.left - 6) + "\" y=\"" + num(f.y(t) + 4) + "\" text-anchor=\"end\">" +
           esc(y_label(t)) + "</text>";
  }
  if (x_ticks) {
    for (double t : ticks(f.x0, f.x1, 6)) {
      out += "<text x=\"" + num(f.x(t)) + "\" y=\"" + num(f.h - f.bottom + 16) +
             "\" text-anchor=\"middle\">" + esc(x_label(t)) + "</text>";
    }
  }
  out += "<line x1=\"" + num(f.left) + "\" x2=\"" + num(f.w - f.right) + "\" y1=\"" + num(f.y(f.y0)) +
         "\" y2=\"" + num(f.y(f.y0)) + "\" class=\"axis\"/>";
  out += "<text x=\"" + num((f.left + f.w - f.right) / 2) + "\" y=\"" + num(f.h - 4) +
         "\" text-anchor=\"middle\">" + esc(x_title) + "</text>";
  out += "<text x=\"12\" y=\"" + num(f.h / 2 - 10) + "\" text-anchor=\"middle\" transform=\"rotate(-90 12 " +
         num(f.h / 2 - 10) + ")\">" + esc(y_title) + "</text>";
  return out + "</g>";
}

// Horizontal bars, one per label.
std::string bar_chart(const std::vector<std::pair<std::string, double>>& bars, const Format& format,
                      const std::string& title) {
  Frame f;
  f.left = 150;
  f.h = 30 + 22.0 * static_cast<double>(bars.size());
  double top = 0;
  for (const auto& b : bars) top = std::max(top, b.second);
  if (top <= 0) top = 1;
  std::string out = svg_open(f, title) + "<g class=\"data\">";
  for (size_t i = 0; i < bars.size(); ++i) {
    const double y = 8 + 22.0 * static_cast<double>(i);
    const double len = (f.w - f.left - 90) * bars[i].second / top;
    out += "<text x=\"" + num(f.left - 8) + "\" y=\"" + num(y + 13) +
           "\" text-anchor=\"end\" class=\"label\">" + esc(bars[i].first) + "</text>";
    out += "<rect x=\"" + num(f.left) + "\" y=\"" + num(y) + "\" width=\"" + num(std::max(len, 0.5)) +
           "\" height=\"16\" class=\"bar\"><title>" + esc(bars[i].first + ": " + format(bars[i].second)) +
           "</title></rect>";
    out += "<text x=\"" + num(f.left + len + 6) + "\" y=\"" + num(y + 13) + "\">" +
           esc(format(bars[i].second)) + "</text>";
  }
  return out + "</g></svg>";
}

struct Series {
  std::string name;
  std::vector<double> values;
  std::string css;  // class of its marks
};

// Overlaid histograms over a shared range from 0 (log-spaced when the values span decades).
std::string histogram(const std::vector<Series>& series, const Format& x_format, const std::string& x_title,
                      const std::string& title) {
  double lo = INFINITY, hi = 0;
  for (const Series& s : series)
    for (double v : s.values)
      if (v > 0 && std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!(hi > 0)) return "<p class=\"muted\">no values to plot</p>";
  // Values far below the largest (a spanning tree's edges start at 0) do not make the scale logarithmic.
  lo = std::max(lo, 1e-3 * hi);
  const bool log = hi / lo > 100;
  const auto t = [&](double v) { return log ? std::log10(std::max(v, lo)) : v; };
  Frame f;
  f.x0 = log ? std::log10(lo) : 0;
  f.x1 = t(hi) + (log ? 0.05 : 0.02 * hi);
  constexpr int kBins = 24;
  std::vector<std::vector<int>> counts(series.size(), std::vector<int>(kBins, 0));
  int top = 1;
  for (size_t s = 0; s < series.size(); ++s) {
    for (double v : series[s].values) {
      if (!std::isfinite(v) || v < 0) continue;
      const int b = std::clamp(static_cast<int>((t(v) - f.x0) / (f.x1 - f.x0) * kBins), 0, kBins - 1);
      top = std::max(top, ++counts[s][b]);
    }
  }
  f.y1 = top * 1.1;
  const Format x_label = [&](double v) { return x_format(log ? std::pow(10.0, v) : v); };
  std::string out = svg_open(f, title) + axes(
                                             f, x_label, [](double v) { return num(v, 0); },
                                             x_title + (log ? " (log scale)" : ""), "pairs");
  out += "<g class=\"data\">";
  const double width = (f.x(f.x1) - f.x(f.x0)) / kBins;
  for (size_t s = 0; s < series.size(); ++s) {
    for (int b = 0; b < kBins; ++b) {
      if (counts[s][b] == 0) continue;
      const double from = f.x0 + (f.x1 - f.x0) * b / kBins;
      const double x = f.x(from) + width * static_cast<double>(s) / static_cast<double>(series.size());
      out += "<rect class=\"" + series[s].css + "\" x=\"" + num(x) + "\" y=\"" + num(f.y(counts[s][b])) +
             "\" width=\"" + num(width / static_cast<double>(series.size())) + "\" height=\"" +
             num(f.y(0) - f.y(counts[s][b])) + "\"><title>" +
             esc(series[s].name + ": " + std::to_string(counts[s][b]) + " from " + x_label(from)) +
             "</title></rect>";
    }
  }
  out += "</g><g class=\"legend\">";
  for (size_t s = 0; s < series.size(); ++s) {
    const double x = f.w - f.right - 180, y = f.top + 6 + 16.0 * static_cast<double>(s);
    out += "<rect class=\"" + series[s].css + "\" x=\"" + num(x) + "\" y=\"" + num(y - 9) +
           "\" width=\"12\" height=\"10\"/><text x=\"" + num(x + 18) + "\" y=\"" + num(y) + "\">" +
           esc(series[s].name) + "</text>";
  }
  return out + "</g></svg>";
}

// One polyline per trace: value per iteration.
std::string traces(const std::vector<Series>& lines, const Format& y_format, const std::string& title) {
  size_t longest = 0;
  double lo = INFINITY, hi = 0;
  for (const Series& l : lines) {
    longest = std::max(longest, l.values.size());
    for (double v : l.values)
      if (std::isfinite(v)) hi = std::max(hi, v), lo = std::min(lo, v);
  }
  if (longest < 2 || !(hi > 0)) return "<p class=\"muted\">no ICP traces in the workspace</p>";
  Frame f;
  f.h = 260;
  f.x0 = 1;
  f.x1 = static_cast<double>(longest);
  // The values' own range: ICP from a good start changes the error by a few per cent.
  const double margin = 0.05 * std::max(hi - lo, 1e-3 * hi);
  f.y0 = std::max(0.0, lo - margin);
  f.y1 = hi + margin;
  std::string out =
      svg_open(f, title) + axes(
                               f, [](double v) { return num(v, 0); }, y_format, "ICP iteration", "RMSE");
  out += "<g class=\"data\">";
  for (const Series& l : lines) {
    if (l.values.size() < 2) continue;
    std::string points;
    for (size_t i = 0; i < l.values.size(); ++i)
      points += num(f.x(static_cast<double>(i + 1))) + "," + num(f.y(l.values[i])) + " ";
    out += "<polyline class=\"trace " + l.css + "\" points=\"" + points + "\"><title>" +
           esc(l.name + ": " + y_format(l.values.front()) + " \u2192 " + y_format(l.values.back()) + " in " +
               std::to_string(l.values.size()) + " iterations") +
           "</title></polyline>";
  }
  return out + "</g></svg>";
}

// The pair graph: scans where their scanners stood, seen along the axis the positions vary least,
// pairs as edges styled by what became of them.
std::string pair_graph(const ReportData& d) {
  const double w = 720, h = 520, pad = 56;
  std::vector<Eigen::Vector2d> at(d.scans.size(), Eigen::Vector2d::Zero());
  std::vector<size_t> placed, unplaced;
  for (size_t i = 0; i < d.scans.size(); ++i) (d.scans[i].has_position ? placed : unplaced).push_back(i);
  if (placed.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (size_t i : placed) mean += d.scans[i].position;
    mean /= static_cast<double>(placed.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (size_t i : placed) cov += (d.scans[i].position - mean) * (d.scans[i].position - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    const Eigen::Vector3d a = eig.eigenvectors().col(2), b = eig.eigenvectors().col(1);
    for (size_t i : placed)
      at[i] = Eigen::Vector2d((d.scans[i].position - mean).dot(a), (d.scans[i].position - mean).dot(b));
  } else {
    // Too few positions to lay out: a circle in project order.
    for (size_t i : placed) unplaced.push_back(i);
    std::sort(unplaced.begin(), unplaced.end());
    placed.clear();
  }
  if (placed.empty()) {
    for (size_t k = 0; k < unplaced.size(); ++k) {
      const double angle =
          2 * M_PI * static_cast<double>(k) / static_cast<double>(std::max<size_t>(1, unplaced.size()));
      at[unplaced[k]] = Eigen::Vector2d(std::cos(angle), std::sin(angle));
      placed.push_back(unplaced[k]);
    }
    unplaced.clear();
  }
  // Fit into the picture (same scale on both axes), unregistered scans in a row at the bottom.
  Eigen::AlignedBox2d box;
  for (size_t i : placed) box.extend(at[i]);
  const double bottom_row = unplaced.empty() ? 0 : 40;
  const double scale = std::min((w - 2 * pad) / std::max(box.sizes().x(), 1e-12),
                                (h - 2 * pad - bottom_row) / std::max(box.sizes().y(), 1e-12));
  const Eigen::Vector2d centre = box.center();
  for (size_t i : placed) {
    at[i] = Eigen::Vector2d(w / 2, (h - bottom_row) / 2) +
            scale * Eigen::Vector2d(at[i].x() - centre.x(), centre.y() - at[i].y());
  }
  // Nodes closer than a label's width push each other apart a little (a few rounds).
  for (int round = 0; round < 60; ++round) {
    for (size_t p = 0; p < placed.size(); ++p)
      for (size_t q = p + 1; q < placed.size(); ++q) {
        Eigen::Vector2d delta = at[placed[q]] - at[placed[p]];
        const double dist = delta.norm();
        if (dist >= 42) continue;
        if (dist < 1e-6) delta = Eigen::Vector2d(1, 0.5);
        const Eigen::Vector2d push = 0.5 * (42 - dist) * delta.normalized();
        at[placed[p]] -= push;
        at[placed[q]] += push;
      }
  }
  for (size_t k = 0; k < unplaced.size(); ++k)
    at[unplaced[k]] = Eigen::Vector2d(pad + 70.0 * static_cast<double>(k), h - 24);

  std::map<std::string, size_t> index;
  for (size_t i = 0; i < d.scans.size(); ++i) index[d.scans[i].name] = i;
  double top_residual = 1;
  for (const PairRow& p : d.pairs) top_residual = std::max(top_residual, p.residual_after);
  std::string out = "<svg id=\"pair-graph\" class=\"graph\" viewBox=\"0 0 " + num(w, 0) + " " + num(h, 0) +
                    "\" width=\"" + num(w, 0) + "\" height=\"" + num(h, 0) +
                    "\" role=\"img\" aria-label=\"pair graph\"><g class=\"data\">";
  // Rejected candidates first, so the kept pairs draw over them.
  for (int pass = 0; pass < 2; ++pass) {
    for (const PairRow& p : d.pairs) {
      const bool rejected = p.status == "rejected";
      if (rejected != (pass == 0)) continue;
      const auto s = index.find(p.source), t = index.find(p.target);
      if (s == index.end() || t == index.end()) continue;
      std::string tip = p.source + " \u2192 " + p.target + ": " + p.status;
      if (p.overlap >= 0) tip += "; overlap " + readable_percent(p.overlap);
      if (p.fitness >= 0) tip += "; fitness " + readable_percent(p.fitness);
      if (p.plane_rmse >= 0) tip += "; plane RMSE " + readable_length(p.plane_rmse, d.units);
      if (p.residual_after >= 0)
        tip += "; residual " + residual(p.residual_before) + " \u2192 " + residual(p.residual_after);
      if (!p.reason.empty()) tip += "; " + p.reason;
      std::string style;
      if (p.status == "accepted") {
        // Green for a residual near 0 through amber to red at the graph's largest.
        const double share = std::clamp(p.residual_after / top_residual, 0.0, 1.0);
        const int hue = static_cast<int>(std::lround(130 * (1 - share)));
        style = " style=\"stroke:hsl(" + std::to_string(hue) + ",65%,38%)\"";
      }
      out += "<line class=\"edge " + p.status + "\" x1=\"" + num(at[s->second].x()) + "\" y1=\"" +
             num(at[s->second].y()) + "\" x2=\"" + num(at[t->second].x()) + "\" y2=\"" +
             num(at[t->second].y()) + "\"" + style + "><title>" + esc(tip) + "</title></line>";
    }
  }
  for (size_t i = 0; i < d.scans.size(); ++i) {
    const ScanRow& s = d.scans[i];
    const std::string cls = !s.registered
                                ? "unregistered"
                                : (!s.determined ? "undetermined" : (s.fixed ? "fixed" : "registered"));
    std::string tip = s.name + " (" + s.file + "): " + readable_count(s.points) + " points";
    if (s.fixed) tip += "; fixed scan (the world frame)";
    if (!s.registered) tip += "; not registered";
    if (!s.determined) tip += "; not determined: " + s.undetermined;
    out += "<g class=\"node " + cls + "\"><circle cx=\"" + num(at[i].x()) + "\" cy=\"" + num(at[i].y()) +
           "\" r=\"9\"><title>" + esc(tip) + "</title></circle><text x=\"" + num(at[i].x()) + "\" y=\"" +
           num(at[i].y() - 13) + "\" text-anchor=\"middle\">" + esc(s.name) + "</text></g>";
  }
  out += "</g></svg>";
  out +=
      "<p class=\"legend\"><span class=\"key accepted\"></span>accepted (colour: residual after relaxation, "
      "green "
      "low, red high) <span class=\"key degenerate\"></span>degenerate <span class=\"key "
      "pruned\"></span>pruned "
      "<span class=\"key rejected\"></span>rejected <span class=\"dot fixed\"></span>fixed scan <span "
      "class=\"dot "
      "undetermined\"></span>undetermined <span class=\"dot unregistered\"></span>not registered. Hover for "
      "figures.</p>";
  return out;
}

std::string stage_table(const ReportData& d) {
  std::string out =
      "<table><thead><tr><th>stage</th><th>state</th><th class=\"n\">wall</th><th class=\"n\">CPU</th><th "
      "class=\"n\">peak memory</th><th>figures</th></tr></thead><tbody>";
  for (const StageRow& s : d.stages) {
    std::string figures;
    for (const auto& line : s.summary) figures += (figures.empty() ? "" : "<br>") + esc(line);
    out += "<tr class=\"state-" + esc(s.state) + "\"><td>" + esc(s.name) + "</td><td>" + esc(s.state) +
           (s.reason.empty() ? "" : " <span class=\"muted\">(" + esc(s.reason) + ")</span>") +
           "</td><td class=\"n\">" + (s.recorded ? readable_duration(s.wall_seconds) : "\u2013") +
           "</td><td class=\"n\">" + (s.recorded ? readable_duration(s.cpu_seconds) : "\u2013") +
           "</td><td class=\"n\">" +
           (s.recorded && s.peak_rss_mb > 0 ? readable_memory(s.peak_rss_mb) : "\u2013") + "</td><td>" +
           figures + "</td></tr>";
  }
  return out + "</tbody></table>";
}

std::string scan_table(const ReportData& d) {
  const Format len = [&](double v) { return readable_length(v, d.units); };
  const Format deg = [](double v) { return readable_angle(v); };
  const Format res = residual;
  std::string out =
      "<table><thead><tr><th>scan</th><th>file</th><th class=\"n\">points read</th><th class=\"n\">after "
      "preprocess</th><th>pose</th><th class=\"n\">\u03c3 rotation</th><th class=\"n\">\u03c3 "
      "translation</th><th class=\"n\">moved by relaxation</th><th class=\"n\">worst edge residual before "
      "\u2192 after</th></tr></thead><tbody>";
  for (const ScanRow& s : d.scans) {
    std::string pose =
        s.registered ? (s.fixed ? "fixed (world frame)" : (s.determined ? "determined" : "undetermined"))
                     : "not registered";
    if (!s.undetermined.empty()) pose += " <span class=\"muted\">(" + esc(s.undetermined) + ")</span>";
    std::string moved = "\u2013";
    if (s.change_rotation_deg >= 0)
      moved = readable_angle(s.change_rotation_deg) + ", " + len(s.change_translation);
    out += "<tr><td>" + esc(s.name) + "</td><td>" + esc(s.file) + "</td><td class=\"n\">" +
           (s.raw_points ? readable_count(s.raw_points) : "\u2013") + "</td><td class=\"n\">" +
           (s.points ? readable_count(s.points) : "\u2013") + "</td><td>" + pose + "</td><td class=\"n\">" +
           or_dash(s.rotation_std_deg, deg) + "</td><td class=\"n\">" + or_dash(s.translation_std, len) +
           "</td><td class=\"n\">" + moved + "</td><td class=\"n\">" + or_dash(s.residual_before, res) +
           " \u2192 " + or_dash(s.residual_after, res) + "</td></tr>";
  }
  return out + "</tbody></table>";
}

std::string pair_table(const ReportData& d) {
  const Format len = [&](double v) { return readable_length(v, d.units); };
  const Format pct = [](double v) { return readable_percent(v); };
  const Format res = residual;
  std::string kept, rejected;
  size_t rejected_count = 0;
  for (const PairRow& p : d.pairs) {
    const std::string row =
        "<tr class=\"pair " + p.status + "\"><td>" + esc(p.source) + " \u2192 " + esc(p.target) +
        "</td><td>" + esc(p.status) + "</td><td class=\"n\">" + or_dash(p.overlap, pct) +
        "</td><td class=\"n\">" + or_dash(p.fitness, pct) + "</td><td class=\"n\">" + or_dash(p.rmse, len) +
        "</td><td class=\"n\">" + or_dash(p.plane_rmse, len) + "</td><td class=\"n\">" +
        (p.iterations > 0 ? std::to_string(p.iterations) : "\u2013") + "</td><td class=\"n\">" +
        or_dash(p.residual_before, res) + " \u2192 " + or_dash(p.residual_after, res) + "</td><td>" +
        esc(p.reason.empty() ? p.weak : p.reason) + "</td></tr>";
    if (p.status == "rejected") {
      rejected += row;
      ++rejected_count;
    } else {
      kept += row;
    }
  }
  const std::string head =
      "<table><thead><tr><th>pair</th><th>status</th><th class=\"n\">overlap</th><th "
      "class=\"n\">fitness</th><th "
      "class=\"n\">ICP RMSE</th><th class=\"n\">plane RMSE (final poses)</th><th "
      "class=\"n\">iterations</th><th "
      "class=\"n\">residual before \u2192 after</th><th>note</th></tr></thead><tbody>";
  std::string out = head + kept + "</tbody></table>";
  if (rejected_count > 0) {
    out += "<details><summary>" + std::to_string(rejected_count) + " rejected candidate pairs</summary>" +
           head + rejected + "</tbody></table></details>";
  }
  return out;
}

std::string evaluation_section(const ReportData& d) {
  if (!d.registration_evaluation && !d.mesh_evaluation) return "";
  const Format len = [&](double v) { return readable_length(v, d.units); };
  std::string out = "<section id=\"evaluation\"><h2>Against the ground truth</h2>";
  if (d.registration_evaluation) {
    const RegistrationEvaluation& e = *d.registration_evaluation;
    out += "<p>Poses from <code>" + esc(e.poses_from) +
           "</code>, relative to the first scan: rotation median " + readable_angle(e.scan_rotation.median) +
           ", max " + readable_angle(e.scan_rotation.max) + "; translation median " +
           len(e.scan_translation.median) + ", max " + len(e.scan_translation.max) + " (" +
           std::to_string(e.scan_rotation.count) +
           " scans). Pairs: " + std::to_string(e.pair_rotation.count) + " accepted, rotation error median " +
           readable_angle(e.pair_rotation.median) + ", max " + readable_angle(e.pair_rotation.max) + ".</p>";
    if (e.spread.pairs > 0) {
      out += "<p>How well the scans fit each other (sum of the overlap spreads over " +
             std::to_string(e.spread.pairs) + " pairs): " + len(e.spread.estimate_sum) +
             " under these poses, " + len(e.spread.truth_sum) +
             " under the ground truth; these poses fit better in " + std::to_string(e.spread.estimate_lower) +
             " of " + std::to_string(e.spread.pairs) + " pairs.</p>";
    }
    out +=
        "<details><summary>per scan</summary><table><thead><tr><th>scan</th><th class=\"n\">rotation "
        "error</th><th class=\"n\">translation error</th></tr></thead><tbody>";
    for (const ScanPoseError& s : e.scans) {
      out += "<tr><td>" + esc(s.scan) + "</td><td class=\"n\">" +
             (s.registered ? readable_angle(s.rotation_deg) : "not registered") + "</td><td class=\"n\">" +
             (s.registered ? len(s.translation) : "") + "</td></tr>";
    }
    out += "</tbody></table></details>";
  }
  if (d.mesh_evaluation) {
    const MeshEvaluation& m = *d.mesh_evaluation;
    out +=
        "<table><thead><tr><th>mesh against</th><th class=\"n\">accuracy mean</th><th "
        "class=\"n\">median</th><th "
        "class=\"n\">max</th><th class=\"n\">completeness mean</th><th class=\"n\">within " +
        esc(len(m.tolerance)) + "</th></tr></thead><tbody>";
    const auto row = [&](const MeshComparison& c) {
      out += "<tr><td>" + esc(c.against) + "</td><td class=\"n\">" + len(c.metrics.accuracy.mean) +
             "</td><td class=\"n\">" + len(c.metrics.accuracy.median) + "</td><td class=\"n\">" +
             len(c.metrics.accuracy.max) + "</td><td class=\"n\">" + len(c.metrics.completeness.mean) +
             "</td><td class=\"n\">" + readable_percent(c.metrics.completeness_within) + "</td></tr>";
    };
    row(m.scans);
    row(m.registered_scans);
    if (m.reference_mesh) row(*m.reference_mesh);
    out += "</tbody></table>";
  }
  return out + "</section>";
}

std::string json_vector(const Eigen::Vector3d& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "[%.6g,%.6g,%.6g]", v.x(), v.y(), v.z());
  return buf;
}

// The viewer's data: positions relative to the scene's centre (float32), the heat map's distances,
// the mesh's faces and quality, and a camera that looks from where the scanners stood.
std::string view_data(const ReportData& d, double* quality_top) {
  const Eigen::Vector3f centre = d.scene_centre.cast<float>();
  std::string out = "{";
  // Up: the axis the scanner positions vary least along, turned toward where they are (scanners
  // look down on the ground and on a turntable); the camera looks from their mean direction.
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ(), view = Eigen::Vector3d(1, -1, 1).normalized();
  std::vector<Eigen::Vector3d> at;
  for (const ScanRow& s : d.scans)
    if (s.has_position) at.push_back(s.position - d.scene_centre);
  if (at.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : at) mean += p;
    mean /= static_cast<double>(at.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& p : at) cov += (p - mean) * (p - mean).transpose();
    up = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0);
    if (up.dot(mean) < 0) up = -up;
    Eigen::Vector3d side = mean - mean.dot(up) * up;
    if (side.norm() < 1e-9 * std::max(1.0, mean.norm())) side = up.unitOrthogonal();
    view = (side.normalized() + 0.45 * up).normalized();
  }
  const double radius = d.scene_radius > 0 ? d.scene_radius : 1;
  out += "\"radius\":" + significant(radius, 6) + ",\"up\":" + json_vector(up) +
         ",\"view\":" + json_vector(view);
  if (d.heat && !d.heat->points.empty()) {
    std::vector<float> xyz;
    xyz.reserve(3 * d.heat->points.size());
    for (const auto& p : d.heat->points)
      for (int k = 0; k < 3; ++k) xyz.push_back(p[k] - centre[k]);
    const double spacing = d.resolution > 0 ? d.resolution : radius / 300;
    out += ",\"cloud\":{\"positions\":\"" + base64(xyz.data(), xyz.size() * sizeof(float)) +
           "\",\"distance\":\"" + base64(d.heat->distance.data(), d.heat->distance.size() * sizeof(float)) +
           "\",\"range\":" + significant(d.heat->range > 0 ? d.heat->range : spacing, 6) +
           ",\"pointSize\":" + significant(2.5 * spacing, 6) + "}";
  }
  if (d.mesh && !d.mesh->faces.empty()) {
    std::vector<float> xyz;
    for (const auto& p : d.mesh->vertices)
      for (int k = 0; k < 3; ++k) xyz.push_back(p[k] - centre[k]);
    std::vector<uint32_t> indices;
    for (const auto& f : d.mesh->faces)
      for (int k = 0; k < 3; ++k) indices.push_back(static_cast<uint32_t>(f[k]));
    out += ",\"mesh\":{\"positions\":\"" + base64(xyz.data(), xyz.size() * sizeof(float)) +
           "\",\"indices\":\"" + base64(indices.data(), indices.size() * sizeof(uint32_t)) + "\"";
    if (!d.mesh->quality.empty()) {
      std::vector<float> sorted = d.mesh->quality;
      const size_t at95 =
          std::min(sorted.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(sorted.size())));
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(at95), sorted.end());
      *quality_top = sorted[at95] > 0 ? sorted[at95] : 1;
      out += ",\"quality\":\"" + base64(d.mesh->quality.data(), d.mesh->quality.size() * sizeof(float)) +
             "\",\"qualityRange\":" + significant(*quality_top, 6);
    }
    out += "}";
  }
  return out + "}";
}

const char* kStyle = R"css(
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#222;margin:0;background:#fafaf8}
main{max-width:1180px;margin:0 auto;padding:16px 24px 48px}
h1{font-size:24px;margin:8px 0 4px}h2{font-size:19px;margin:28px 0 8px;border-bottom:1px solid #ddd;padding-bottom:4px}
h3{font-size:15px;margin:18px 0 6px}
table{border-collapse:collapse;margin:6px 0 10px;font-size:13px}th,td{padding:3px 8px;border-bottom:1px solid #e6e6e2;text-align:left;vertical-align:top}
th{background:#f0f0ec}td.n,th.n{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.muted{color:#777}.facts{display:flex;flex-wrap:wrap;gap:10px;margin:8px 0}
.fact{background:#fff;border:1px solid #e2e2dc;border-radius:6px;padding:6px 12px}.fact b{display:block;font-size:17px}
svg text{font-size:11px;fill:#444}svg .grid{stroke:#e4e4e0}svg .axis{stroke:#888}
svg .bar{fill:#4a78a8}.h-before{fill:#c9a04a}.h-after{fill:#3f7f5f}.trace{fill:none;stroke:#4a78a8;stroke-width:1.2;opacity:.7}
.trace.degenerate{stroke:#c77c1e}.graph{background:#fff;border:1px solid #e2e2dc;border-radius:6px}
.edge{stroke-width:2.6;stroke-linecap:round}.edge.rejected{stroke:#c8c8c8;stroke-width:1;stroke-dasharray:2 3}
.edge.pruned{stroke:#d03030;stroke-dasharray:7 4}.edge.degenerate{stroke:#d08a20;stroke-dasharray:5 2}.edge.aligned{stroke:#888}
.node circle{fill:#2f5f8f;stroke:#fff;stroke-width:2}.node.fixed circle{fill:#111}.node.undetermined circle{fill:#d08a20}
.node.unregistered circle{fill:#bbb}.node text{font-size:11px;fill:#222;paint-order:stroke;stroke:#fff;stroke-width:3px}
.legend .key{display:inline-block;width:22px;height:0;border-top:3px solid #3f8f4f;margin:0 4px 3px 10px}
.legend .key.degenerate{border-top:3px dashed #d08a20}.legend .key.pruned{border-top:3px dashed #d03030}
.legend .key.rejected{border-top:2px dotted #bbb}.legend .dot{display:inline-block;width:10px;height:10px;border-radius:50%;background:#2f5f8f;margin:0 4px 0 10px}
.legend .dot.fixed{background:#111}.legend .dot.undetermined{background:#d08a20}.legend .dot.unregistered{background:#bbb}
.finding{border-left:4px solid #4a78a8;background:#fff;padding:6px 10px;margin:6px 0}.finding.warning{border-color:#d08a20}
.finding .advice{color:#555}tr.pair.pruned td{color:#b02020}tr.state-failed td{color:#b02020}
#s2m-view{width:100%;height:540px;background:#f4f4f2;border:1px solid #e2e2dc;border-radius:6px}
.views button{font:inherit;padding:3px 10px;margin-right:4px;border:1px solid #bbb;background:#fff;border-radius:4px;cursor:pointer}
.views button.on{background:#2f5f8f;color:#fff;border-color:#2f5f8f}
.scale{display:inline-block;width:180px;height:10px;vertical-align:middle;margin:0 6px;border:1px solid #ccc}
.scale.div{background:linear-gradient(90deg,#2166d9,#ebebe0,#d9261a)}.scale.seq{background:linear-gradient(90deg,#450054,#3b528c,#21918c,#5ec962,#fde725)}
.plots{display:flex;flex-wrap:wrap;gap:18px}.plots figure{margin:0}.plots figcaption{font-size:12px;color:#555}
body.nodata svg .data,body.nodata svg .legend{visibility:hidden}
)css";

}  // namespace

std::string base64(const void* data, size_t bytes) {
  static const char* kDigits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* in = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((bytes + 2) / 3 * 4);
  for (size_t i = 0; i < bytes; i += 3) {
    const unsigned a = in[i], b = i + 1 < bytes ? in[i + 1] : 0, c = i + 2 < bytes ? in[i + 2] : 0;
    const unsigned triple = (a << 16) | (b << 8) | c;
    out += kDigits[(triple >> 18) & 63];
    out += kDigits[(triple >> 12) & 63];
    out += i + 1 < bytes ? kDigits[(triple >> 6) & 63] : '=';
    out += i + 2 < bytes ? kDigits[triple & 63] : '=';
  }
  return out;
}

std::string html_escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string render_report_html(const ReportData& d, const std::string& viewer) {
  const Format len = [&](double v) { return readable_length(v, d.units); };
  std::ostringstream page;
  page << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
       << "<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">"
       << "<title>" << esc(d.project_name) << " \u2013 scan2mesh report</title><style>" << kStyle
       << "</style></head>"
       << "<body><script>if(location.hash==='#nodata')document.body.classList.add('nodata');</script><main>";

  // 1. Summary.
  size_t raw = 0, points = 0, registered = 0;
  double wall = 0, cpu = 0, peak = 0;
  for (const ScanRow& s : d.scans) raw += s.raw_points, points += s.points, registered += s.registered;
  for (const StageRow& s : d.stages) {
    if (!s.recorded) continue;
    wall += s.wall_seconds;
    cpu += s.cpu_seconds;
    peak = std::max(peak, s.peak_rss_mb);
  }
  size_t accepted = 0;
  for (const PairRow& p : d.pairs) accepted += p.status == "accepted" || p.status == "degenerate";
  page << "<h1>" << esc(d.project_name) << "</h1><p class=\"muted\">" << esc(d.project_file)
       << " \u00b7 workspace " << esc(d.workspace) << " \u00b7 scan2mesh " << esc(d.version)
       << " \u00b7 written " << esc(d.generated) << "</p><div class=\"facts\" id=\"summary\">"
       << "<div class=\"fact\"><b>" << d.scans.size() << "</b>scans, " << registered << " registered</div>"
       << "<div class=\"fact\"><b>" << readable_count(raw) << "</b>points read</div>"
       << "<div class=\"fact\"><b>" << readable_count(points) << "</b>after preprocessing</div>"
       << "<div class=\"fact\"><b>" << (d.resolution > 0 ? len(d.resolution) : "\u2013")
       << "</b>resolution</div>"
       << "<div class=\"fact\"><b>" << accepted << " of " << d.pairs.size()
       << "</b>candidate pairs kept</div>"
       << "<div class=\"fact\"><b>" << readable_duration(wall) << "</b>wall (" << readable_duration(cpu)
       << " CPU)</div><div class=\"fact\"><b>" << (peak > 0 ? readable_memory(peak) : "\u2013")
       << "</b>peak memory</div></div>";

  // 6 comes early: what to look at.
  page << "<section id=\"findings\"><h2>What to look at</h2>";
  for (const Finding& f : d.findings) {
    page << "<div class=\"finding " << esc(f.severity) << "\"><b>" << esc(f.what) << "</b>";
    if (!f.advice.empty()) page << "<div class=\"advice\">" << esc(f.advice) << "</div>";
    page << "</div>";
  }
  for (const std::string& n : d.notes) page << "<p class=\"muted\">" << esc(n) << "</p>";
  page << "</section>";

  page << "<section id=\"stages\"><h2>Stages</h2>" << stage_table(d);
  std::vector<std::pair<std::string, double>> times;
  for (const StageRow& s : d.stages)
    if (s.recorded) times.emplace_back(s.name, s.wall_seconds);
  if (!times.empty())
    page << bar_chart(
        times, [](double v) { return readable_duration(v); }, "wall time per stage");
  page << "</section>";

  // 2. The pair graph.
  page << "<section id=\"graph\"><h2>Pair graph</h2>" << pair_graph(d) << "</section>";

  // 4 and 5. The 3D view.
  page << "<section id=\"view\"><h2>3D view</h2>";
  double quality_top = 0;
  const std::string view = view_data(d, &quality_top);
  if (viewer.empty()) {
    page
        << "<p class=\"muted\">This scan2mesh was built without the 3D viewer (npm was not found when it was "
           "built).</p>";
  } else {
    page << "<div class=\"views\">";
    if (d.heat) page << "<button data-view=\"heat\">registration heat map</button>";
    if (d.mesh) page << "<button data-view=\"mesh\">mesh</button>";
    if (d.mesh && !d.mesh->quality.empty())
      page << "<button data-view=\"quality\">mesh: distance to the data</button>";
    page << " <span class=\"muted\">drag to turn, scroll to zoom, right-drag to pan</span></div>";
    if (d.heat) {
      page << "<p data-legend=\"heat\">" << readable_count(d.heat->points.size())
           << " points shown, coloured by the distance to the nearest other scan's surface: "
           << "<span class=\"muted\">\u2212" << esc(len(d.heat->range))
           << "</span><span class=\"scale div\"></span>"
           << "<span class=\"muted\">+" << esc(len(d.heat->range)) << "</span>; grey: no other scan within "
           << esc(len(2 * d.resolution)) << ". Median |distance| " << esc(len(d.heat->median)) << " over "
           << readable_percent(d.heat->points.empty() ? 0
                                                      : static_cast<double>(d.heat->overlapping) /
                                                            static_cast<double>(d.heat->points.size()))
           << " of the points that overlap.</p>";
    }
    if (d.mesh) {
      page << "<p data-legend=\"mesh\" hidden>" << readable_count(d.mesh->faces.size()) << " faces shown of "
           << readable_count(d.mesh->faces_full) << ".</p>";
      if (!d.mesh->quality.empty()) {
        page << "<p data-legend=\"quality\" hidden>Distance from each vertex to the nearest merged point: "
             << "<span class=\"muted\">0</span><span class=\"scale seq\"></span><span class=\"muted\">"
             << esc(len(quality_top)) << "</span> (95th percentile and above).</p>";
      }
    }
    page << "<div id=\"s2m-view\"></div>";
  }
  page << "</section>";

  // 3. Per pair and per scan.
  const Format res = residual;
  page << "<section id=\"pairs\"><h2>Pairs</h2><div class=\"plots\">";
  std::vector<Series> lines;
  for (const PairRow& p : d.pairs)
    if (p.error_trace.size() >= 2 && p.status != "rejected")
      lines.push_back({p.source + " \u2192 " + p.target, p.error_trace, p.status});
  page << "<figure>" << traces(lines, len, "ICP error per iteration")
       << "<figcaption>ICP RMSE per iteration, one line per kept pair (levels of a pyramid follow each "
          "other)</figcaption></figure>";
  Series before{"before relaxation", {}, "h-before"}, after{"after relaxation", {}, "h-after"};
  for (const PairRow& p : d.pairs) {
    if (p.residual_before >= 0) before.values.push_back(p.residual_before);
    if (p.residual_after >= 0) after.values.push_back(p.residual_after);
  }
  page << "<figure>" << histogram({before, after}, res, "whitened edge residual", "edge residuals")
       << "<figcaption>Pose-graph edge residuals (whitened: 1 is the pairs' own noise) at the relaxation's "
          "start "
          "and at its end</figcaption></figure></div>"
       << pair_table(d) << "</section>";

  page << "<section id=\"scans\"><h2>Scans</h2>";
  std::vector<std::pair<std::string, double>> moved;
  for (const ScanRow& s : d.scans)
    if (s.change_rotation_deg >= 0) moved.emplace_back(s.name, s.change_rotation_deg);
  if (!moved.empty()) {
    page << "<figure>"
         << bar_chart(
                moved, [](double v) { return readable_angle(v); }, "pose change")
         << "<figcaption>Rotation from the relaxation's start (" << esc(d.relaxation_start)
         << ") to the relaxed pose</figcaption></figure>";
  }
  page << scan_table(d) << "</section>";

  if (d.model) {
    const ModelReport& m = *d.model;
    const bool refined = std::any_of(m.scans.begin(), m.scans.end(),
                                     [](const ModelDeviation& s) { return s.placed == "refined"; });
    page << "<section id=\"model\"><h2>Against the model</h2><p>The registered scans, as one rigid set"
         << (refined ? " and then each alone" : "") << ", fitted to <code>" << esc(m.model)
         << "</code> (placed by " << esc(m.start) << ", then " << m.icp_iterations
         << " ICP iterations against its triangles: fitness " << readable_percent(m.fitness) << ", RMS "
         << esc(len(m.rmse))
         << "). Each scan's distance to the model, and how it was placed (with the set; refined alone "
            "after it; alone, the registration having left it unposed):</p>";
    if (!m.unplaced.empty()) {
      page << "<p>Not placed (their features found no placement on the model):";
      for (const std::string& s : m.unplaced) page << " " << esc(s);
      page << "</p>";
    }
    page << "<table><thead><tr><th>scan</th><th>placed</th><th "
            "class=\"n\">median</th><th class=\"n\">RMS</th><th class=\"n\">95th percentile</th><th "
            "class=\"n\">mean signed (+ outside)</th></tr></thead><tbody>";
    for (const ModelDeviation& s : m.scans) {
      page << "<tr><td>" << esc(s.scan) << "</td><td>" << esc(s.placed) << "</td><td class=\"n\">"
           << esc(len(s.median)) << "</td><td class=\"n\">" << esc(len(s.rms)) << "</td><td class=\"n\">"
           << esc(len(s.p95)) << "</td><td class=\"n\">" << esc(len(s.mean_signed)) << "</td></tr>";
    }
    page << "</tbody></table></section>";
  }
  page << evaluation_section(d);
  page << "</main>";
  if (!viewer.empty()) {
    page << "<script type=\"application/json\" id=\"s2m-view-data\">" << view << "</script>";
    // The viewer bundles three.js (MIT licence, kept in the script's legal comments).
    page << "<script>" << viewer << "</script>";
  }
  page << "</body></html>\n";
  return page.str();
}

}  // namespace s2m::report
